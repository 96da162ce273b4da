"""The exact monodromy: variational equations per phase and saltation matrices at the events.

Each phase integrates the state ``y`` together with ``Y = dy/dx`` (2n x section size),
``dY/dt = (df/dy) Y``, with the flow Jacobians of ``derivatives.py``, to its event; there
``Y+ = S Y-`` with the saltation matrix ``S = DR + (f+ - DR f-) grad g^T / (grad g . f-)`` of
the guard ``g`` and reset ``R``: touchdown (the impact and the foot-height guard), liftoff (the
held joints' reset and the vertical-force guard, a KKT multiplier), apex (no reset: ``S`` moves
the point along the flow onto ``zdot = 0``). Then ``DP = project_jacobian Y`` and
``DP`` starts from ``Y = embed_jacobian`` at the apex. One integration replaces the twelve
return maps of central differences; the integrator's error control covers ``Y`` as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from .derivatives import Derivatives, saltation
from .dynamics import PinocchioDynamics
from .events import Fall, FallReason, PhaseName
from .phases import hopper_system

DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-14
"""The leading multipliers at 1e-12 are within 5e-12 of their converged values; at 1e-10 within
1.4e-9 (CHLS)."""


@dataclass(frozen=True)
class VariationalResult:
    """``DP`` (section size squared) and the apex reached, or the fall; ``nfev`` counts
    right-hand side evaluations of the augmented system."""

    matrix: np.ndarray | None
    apex: np.ndarray | None
    fall: Fall | None
    nfev: int


class _Guard:
    """A guard of the state evaluated on the augmented state ``[y, vec(Y)]``."""

    def __init__(self, guard, size: int) -> None:
        self.guard, self.size = guard, size
        self.terminal, self.direction = True, guard.direction

    def __call__(self, t: float, z: np.ndarray) -> float:
        return self.guard.value(np.ascontiguousarray(z[: self.size]))


def variational_monodromy(
    dyn: PinocchioDynamics,
    apex: np.ndarray,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    *,
    method: str = "DOP853",
    max_phase_time: float = 5.0,
    min_leg_length: float | None = None,
    steps: int = 1,
) -> VariationalResult:
    """``DP`` at the apex section state ``apex`` from one integration of the variational
    equations over ``steps`` apex-to-apex steps (tolerances for state and sensitivities alike)."""
    der = Derivatives(dyn)
    leg_min = 0.2 * dyn.hopper.rest_leg_length if min_leg_length is None else min_leg_length
    system = hopper_system(dyn, leg_min)
    section = system.section
    size = 2 * dyn.layout.nq
    cols = dyn.layout.section_size
    y = section.embed(apex)
    Y = section.embed_jacobian.copy()
    t, nfev = 0.0, 0
    descent, stance, ascent = system.phases
    jacobians = {PhaseName.FLIGHT: der.flight_jacobian, PhaseName.STANCE: der.stance_jacobian}
    for phase in [p for _ in range(steps) for p in system.phases]:
        jac = jacobians[phase.mode]

        def rhs(t: float, z: np.ndarray, flow=phase.flow, jac=jac) -> np.ndarray:
            yy = np.ascontiguousarray(z[:size])
            return np.concatenate((flow(t, yy), (jac(yy) @ z[size:].reshape(size, cols)).ravel()))

        sol = solve_ivp(
            rhs,
            (t, t + max_phase_time),
            np.concatenate((y, Y.ravel())),
            method=method,
            rtol=rtol,
            atol=atol,
            events=[_Guard(e.guard, size) for e in phase.exits],
        )
        nfev += sol.nfev
        hit = [k for k, te in enumerate(sol.t_events) if len(te)]
        if sol.status == -1 or not hit or phase.exits[hit[0]].fall is not None:
            way = phase.exits[hit[0]] if hit else None
            reason = (
                way.fall
                if way is not None
                else FallReason.INTEGRATION_FAILED
                if sol.status == -1
                else phase.timeout
            )
            fall = Fall(
                reason,
                float(sol.t[-1]),
                phase.mode,
                f"{reason} in the variational {phase.name}",
                sol.y[:size, -1],
            )
            return VariationalResult(None, None, fall, nfev)
        t = float(sol.t_events[hit[0]][0])
        z = sol.y_events[hit[0]][0]
        y_minus, Y_minus = z[:size].copy(), z[size:].reshape(size, cols)
        f_minus = phase.flow(t, y_minus)
        if phase is descent:
            y, _ = descent.transition.reset.apply(y_minus)
            S = saltation(
                der.impact_jacobian(y_minus), f_minus, stance.flow(t, y), der.touchdown_gradient(y_minus)
            )
        elif phase is stance:
            y, _ = stance.transition.reset.apply(y_minus)
            reset = stance.transition.reset.jacobian(y_minus)
            S = saltation(reset, f_minus, ascent.flow(t, y), der.liftoff_gradient(y_minus))
        else:
            y = y_minus
            S = saltation(np.eye(size), f_minus, np.zeros(size), der.apex_gradient())
        Y = S @ Y_minus
    return VariationalResult(section.project_jacobian @ Y, section.project(y), None, nfev)

"""The exact monodromy: variational equations per phase and saltation matrices at the events.

Each phase integrates the state ``y`` together with ``Y = dy/dx`` (2n x section size),
``dY/dt = (df/dy) Y``, with the flow Jacobians of ``derivatives.py``, to its event; there
``Y+ = S Y-`` with the saltation matrix ``S = DR + (f+ - DR f-) grad g^T / (grad g . f-)`` of
the guard ``g`` and reset ``R``: touchdown (the impact and the foot-height guard), liftoff (the
held joints' reset and the vertical-force guard, a KKT multiplier), apex (no reset: ``S`` moves
the point along the flow onto ``zdot = 0``). ``Y`` starts from ``E`` at the apex
(``StateLayout.section_embedding``), and ``DP = E^T Y``. One integration replaces the twelve
return maps of central differences; the integrator's error control covers ``Y`` as well.

Parameter sensitivities ride along as more columns ``Y_p = dy/dp``: ``dY_p/dt = (df/dy) Y_p +
df/dp``, ``Y_p+ = S Y_p- + dR/dp + (f+ - DR f-) (dg/dp) / (grad g . f-)``, starting from
``d embed/dp`` (a rest length moves the held leg at the apex). The explicit ``df/dp``, ``dR/dp``,
``dg/dp`` and ``d embed/dp`` are central differences between the models at ``p +- h`` evaluated
at the same state (smooth functions of ``p``: about ten digits), so ``dP/dp`` comes from the same
integration as ``DP``.
Lengths in m, times in s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hopper_pin.dynamics.derivatives import Derivatives, saltation
from hopper_pin.dynamics.terms import PinocchioDynamics
from hopper_pin.hybrid.events import Fall, FallReason, PhaseName
from hopper_pin.hybrid.phase_solver import solve_phase
from hopper_pin.hybrid.phases import hopper_system
from hopper_pin.hybrid.resets import ImpactReset
from hopper_pin.hybrid.simulation import collapsed_leg_length
from hopper_pin.settings import VARIATIONAL_ATOL, VARIATIONAL_RTOL


@dataclass(frozen=True)
class VariationalResult:
    """``DP`` (section size squared) and the apex reached, or the fall; ``nfev`` counts
    right-hand side evaluations of the augmented system."""

    matrix: np.ndarray | None
    apex: np.ndarray | None
    fall: Fall | None
    nfev: int
    parameter_jacobian: np.ndarray | None = None
    """``dP/dp`` (section size x parameters), in the order given."""


@dataclass(frozen=True)
class Perturbed:
    """A parameter's models near ``p`` (same backend) and the weights of a difference formula:
    ``df/dp = sum(w_i f(model_i)) / h`` (central: ``p +- h`` with ``+-1/2``; at a bound such as a
    radius of 0, one-sided: ``p, p + h, p + 2h`` with ``-3/2, 2, -1/2``)."""

    name: str
    models: tuple[PinocchioDynamics, ...]
    weights: tuple[float, ...]
    h: float


def variational_monodromy(
    dyn: PinocchioDynamics,
    apex: np.ndarray,
    rtol: float = VARIATIONAL_RTOL,
    atol: float = VARIATIONAL_ATOL,
    *,
    method: str = "DOP853",
    max_phase_time: float = 5.0,
    min_leg_length: float | None = None,
    steps: int = 1,
    parameters: Sequence[Perturbed] = (),
) -> VariationalResult:
    """``DP`` at the apex section state ``apex`` (and ``dP/dp`` for ``parameters``) from one
    integration of the variational equations over ``steps`` apex-to-apex steps (tolerances for
    state and sensitivities alike). A :class:`~hopper_pin.engine.compiled.CompiledDynamics` runs it on
    the compiled core (the same equations in C++)."""
    leg_min = collapsed_leg_length(dyn.hopper) if min_leg_length is None else min_leg_length
    if dyn.engine is not None and method == "DOP853":
        var = dyn.engine.variational(
            apex,
            rtol,
            atol,
            max_phase_time=max_phase_time,
            leg_min=leg_min,
            steps=steps,
            parameters=parameters,
        )
        if var is not None:
            return var
    der, system = Derivatives(dyn), hopper_system(dyn, leg_min)
    layout, size, m = dyn.layout, 2 * dyn.layout.nq, dyn.layout.section_size
    cols = m + len(parameters)
    around = [([hopper_system(d, leg_min) for d in p.models], p.weights, p.h) for p in parameters]

    def d_dp(pick) -> np.ndarray:
        """(size, len(parameters)): the difference formula of ``pick(system)`` over the models."""
        out = np.zeros((size, len(around)))
        for k, (systems, weights, h) in enumerate(around):
            out[:, k] = sum(w * pick(s) for s, w in zip(systems, weights)) / h
        return out

    y = layout.full(apex)
    Y = np.hstack((layout.section_embedding, d_dp(lambda s: s.flows.dyn.layout.full(apex))))
    t, nfev = 0.0, 0
    jacobians = {PhaseName.FLIGHT: der.flight_jacobian, PhaseName.STANCE: der.stance_jacobian}
    for phase in [p for _ in range(steps) for p in system.step]:
        jac = jacobians[phase.mode]
        index = system.phases.index(phase)

        def rhs(t: float, z: np.ndarray, flow=phase.flow, jac=jac, index=index) -> np.ndarray:
            yy = np.ascontiguousarray(z[:size])
            dY = jac(yy) @ z[size:].reshape(size, cols)
            if around:
                dY[:, m:] += d_dp(lambda s: s.phases[index].flow(t, yy))
            return np.concatenate((flow(t, yy), dY.ravel()))

        z0 = np.concatenate((y, Y.ravel()))
        sol = solve_phase(
            rhs, t, z0, t + max_phase_time, phase.guards, method=method, rtol=rtol, atol=atol, size=size
        )
        nfev += sol.nfev
        hit = [] if sol.exit is None else [sol.exit]
        if sol.status == -1 or not hit or phase.exits[hit[0]].fall is not None:
            return VariationalResult(None, None, _fall(sol, phase, hit, size), nfev)
        t, z = float(sol.t_exit), sol.y_exit
        y_minus, Y_minus = z[:size].copy(), z[size:].reshape(size, cols)
        f_minus = phase.flow(t, y_minus)
        y, DR, f_plus, grad = _jump(der, system, phase, t, y_minus)
        Y = saltation(DR, f_minus, f_plus, grad) @ Y_minus
        if around and not phase.transition.ends_step:  # the reset and the guard depend on p too
            reset_p = d_dp(lambda s, i=index, ym=y_minus: s.phases[i].transition.reset(ym))
            guard_p = d_dp(
                lambda s, i=index, ym=y_minus: np.full(size, s.phases[i].transition.guard.value(ym))
            )[0]
            Y[:, m:] += reset_p + np.outer(f_plus - DR @ f_minus, guard_p) / (grad @ f_minus)
    DY = layout.section_embedding.T @ Y
    return VariationalResult(DY[:, :m], layout.section(y), None, nfev, DY[:, m:])


def _fall(sol, phase, hit: list[int], size: int) -> Fall:
    """How the variational integration of ``phase`` ended where it did not reach its exit: the
    solver failed, a fall's guard was hit, or the phase timed out."""
    if sol.status == -1:
        reason = FallReason.INTEGRATION_FAILED
    else:
        reason = phase.exits[hit[0]].fall if hit else phase.timeout
    return Fall(
        reason, float(sol.t[-1]), phase.mode, f"{reason} in the variational {phase.name}", sol.y[:size, -1]
    )


def _jump(der: Derivatives, system, phase, t: float, y_minus: np.ndarray):
    """At the transition of ``phase`` at ``(t, y_minus)``: the state after its reset, the reset's
    Jacobian, the next phase's flow there (zero at the section) and the guard's gradient (for the
    saltation matrix); by the table's reset and guard, as the compiled core takes them."""
    way, size = phase.transition, len(y_minus)
    if way.reset is None:
        y, DR = y_minus, np.eye(size)
    else:
        y = way.reset.apply(y_minus)[0]
        DR = (
            der.impact_jacobian(y_minus)
            if isinstance(way.reset, ImpactReset)
            else way.reset.jacobian(y_minus)
        )
    f_plus = np.zeros(size) if way.ends_step else system.phase(way.to).flow(t, y)
    gradients = {"touchdown": der.touchdown_gradient, "liftoff": der.liftoff_gradient}
    grad = der.apex_gradient() if way.ends_step else gradients[way.guard.name](y_minus)
    return y, DR, f_plus, grad

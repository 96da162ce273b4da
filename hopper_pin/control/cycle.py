"""The controlled cycle and the step map's linearization there.

The *controlled cycle* is the gait whose whole state comes back, ``xdot`` included, with the
first input set within the step as the unknown that balances the energy (Newton's method). At it
the step map ``x_{k+1} = P(x_k; u_k)`` is linearized by Richardson-extrapolated central
differences (``A``, ``B``; an input switched within the step is outside the variational
equations).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from hopper_pin.control.inputs import (
    AT_BOTTOM,
    AT_TOUCHDOWN,
    Fixed,
    StepInputs,
    base_name,
    default_bounds,
    within_step,
)
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.gaits.newton_method import (
    NewtonResult,
    NewtonStatus,
    counted_central_jacobian,
    iterate,
    least_squares_step,
)
from hopper_pin.hybrid.simulation import simulate
from hopper_pin.maps.poincare import central_jacobian
from hopper_pin.model.hopper import Hopper
from hopper_pin.settings import DEFAULT_INPUTS

RTOL, ATOL = 1e-11, 1e-13
"""Integration tolerances of the controlled cycle and its linearization."""


def step_map(hopper: Hopper, inputs: StepInputs, x: np.ndarray, u: np.ndarray, rtol: float = RTOL,
             atol: float = ATOL, dyn=None) -> np.ndarray | None:  # fmt: skip
    """``P(x; u)``: the apex section state one step later with the inputs ``u`` (None: a fall),
    on ``dyn`` (default the default backend's dynamics of ``hopper``)."""
    sim = _one_step(dynamics_class()(hopper) if dyn is None else dyn, x, Fixed(inputs, u), rtol, atol)
    return None if sim is None else sim.apexes[-1]


def _one_step(dyn, x: np.ndarray, controller: Fixed, rtol: float, atol: float):
    """One simulated step from the apex ``x`` under ``controller``, None for a fall."""
    try:
        sim = simulate(dyn, x, 1, rtol=rtol, atol=atol, controller=controller)
    except HopperModelError:  # an input value the model refuses (a leg too short, ...)
        return None
    return sim if sim.success else None


@dataclass(frozen=True)
class ControlledCycle:
    """The gait whose whole state comes back under the inputs ``u`` (``x`` section state)."""

    x: np.ndarray
    u: np.ndarray
    residual: float
    """``max|P(x; u) - x|`` over every section coordinate."""
    nit: int


def controlled_cycle(hopper: Hopper, x0: np.ndarray, inputs: StepInputs, tol: float = 1e-10,
                     max_iter: int = 20, *, backend: str | None = None) -> ControlledCycle:  # fmt: skip
    """Newton's method for ``P(x; u) = x`` with ``xdot`` held at ``x0``'s, the other section
    coordinates and the first input set within the step (at touchdown or at the bottom) unknown
    (every other input at the model's value), to a residual ``max|P(x; u) - x|`` below ``tol``, on
    the engine ``backend`` (``compiled.backend_name``).
    InputError if there is no such input or Newton fails."""
    layout = hopper.layout
    k = layout.index("xdot")
    free = [i for i in range(layout.section_size) if i != k]
    td = [i for i, n in enumerate(inputs.names) if within_step(n)]
    if not td:
        raise InputError(
            "--inputs: the controlled cycle needs an input within the step (e.g. hip.rest@touchdown "
            "or leg.rest@bottom)"
        )
    u0 = np.array([float(hopper.value(base_name(n))) for n in inputs.names])
    j = td[0]
    dyn = dynamics_class(backend)(hopper)

    def unpack(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.array(x0, dtype=float)
        x[free] = w[:-1]
        u = u0.copy()
        u[j] = w[-1]
        return x, u

    def residual(w: np.ndarray) -> np.ndarray | None:
        x, u = unpack(w)
        value = step_map(hopper, inputs, x, u, dyn=dyn)
        return None if value is None else value - x

    w = np.append(np.asarray(x0, dtype=float)[free], u0[j])
    res = iterate(
        residual,
        partial(counted_central_jacobian, residual, steps=1e-6),
        w,
        tol=tol,
        max_iter=max_iter,
        solve=least_squares_step,
    )
    if not res.success:
        raise InputError(f"controlled cycle: {_failure(res)}")
    x, u = unpack(res.u)
    return ControlledCycle(x, u, res.residuals[-1], res.nit)


def _failure(res: NewtonResult) -> str:
    """Why the controlled cycle's Newton failed, in the command's words."""
    if res.status is NewtonStatus.FALLS and not res.residuals:
        return "the hopper falls from the start (no cycle nearby)"
    if res.status is NewtonStatus.FALLS and res.jacobian is None:
        return "a finite-difference point falls"
    if res.status is NewtonStatus.MAX_ITER:
        return f"Newton did not converge in {res.nit} iterations (residual {res.residuals[-1]:.1e})"
    return res.message


def _richardson(f, w: np.ndarray, h: float) -> np.ndarray | None:
    (fine, _), (coarse, _) = central_jacobian(f, w, h), central_jacobian(f, w, 2 * h)
    return None if fine is None or coarse is None else (4 * fine - coarse) / 3


@dataclass(frozen=True)
class EventState:
    """The state where within-step inputs are set (``timing``: ``@touchdown``, right after the
    impact, or ``@bottom``) along the controlled cycle, ``y`` (the full state in the order of
    ``layout.names`` without the base ``x``, which the dynamics do not depend on), and its
    derivatives ``Y = dy/dx`` and ``Yu = dy/du`` with respect to the apex state and the inputs."""

    timing: str
    y: np.ndarray
    Y: np.ndarray
    Yu: np.ndarray


@dataclass(frozen=True)
class StepLinearization:
    """``x_{k+1} - x* = A (x_k - x*) + B (u_k - u*)`` at the controlled cycle, and the states at
    the events within the step where inputs are set (:class:`EventState`, in step order)."""

    cycle: ControlledCycle
    inputs: StepInputs
    A: np.ndarray
    B: np.ndarray
    events: tuple[EventState, ...] = ()


class _Recording(Fixed):
    """:class:`Fixed`, keeping the state at touchdown (after the impact) and at the bottom."""

    def __init__(self, inputs: StepInputs, u: np.ndarray) -> None:
        super().__init__(inputs, u)
        self.states: dict[str, np.ndarray] = {}

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        self.states[AT_TOUCHDOWN] = np.array(y, dtype=float)
        return self.touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        self.states[AT_BOTTOM] = np.array(y, dtype=float)
        return self.bottom


def state_entries(hopper: Hopper) -> list[int]:
    """The entries of the full state that the event states keep: all but the base ``x``.

    Parameters
    ----------
    hopper : Hopper
        The model; ``hopper.layout.names`` orders its full state ``[q, v]``.

    Returns
    -------
    list of int
        Indices into the full state, in its order, of every coordinate (m or rad) and rate (m/s
        or rad/s) but the base's forward position ``x`` (m), which the dynamics do not depend on.
    """
    return [i for i, n in enumerate(hopper.layout.names) if n != "x"]


def _timings(inputs: StepInputs) -> tuple[str, ...]:
    """The events within the step where the inputs' states are kept: touchdown always (every
    controlled cycle has an input within the step), the bottom where an input is set there."""
    return (AT_TOUCHDOWN, AT_BOTTOM) if inputs.at_bottom else (AT_TOUCHDOWN,)


def _step_and_events(
    hopper: Hopper, inputs: StepInputs, x: np.ndarray, u: np.ndarray, dyn
) -> np.ndarray | None:
    """``P(x; u)`` followed by the states at the events of ``_timings`` without the base ``x``,
    one vector (None: a fall)."""
    rec = _Recording(inputs, u)
    sim = _one_step(dyn, x, rec, RTOL, ATOL)
    if sim is None:
        return None
    keep = state_entries(hopper)
    return np.concatenate([sim.apexes[-1]] + [rec.states[t][keep] for t in _timings(inputs)])


def linearize_step(
    hopper: Hopper, cycle: ControlledCycle, inputs: StepInputs, h: float = 1e-5, *, backend: str | None = None
) -> StepLinearization:
    """``A``, ``B`` and the event states' derivatives by Richardson-extrapolated central
    differences (steps ``h`` and ``2h``; each difference one simulated step on ``backend``)."""
    dyn = dynamics_class(backend)(hopper)
    n = hopper.layout.section_size
    at = _step_and_events(hopper, inputs, cycle.x, cycle.u, dyn)
    Dx = _richardson(lambda x: _step_and_events(hopper, inputs, x, cycle.u, dyn), cycle.x, h)
    Du = _richardson(lambda u: _step_and_events(hopper, inputs, cycle.x, u, dyn), cycle.u, h)
    if at is None or Dx is None or Du is None:
        raise InputError("linearization: a finite-difference point falls; the cycle is too close to a fall")
    m = len(hopper.layout.names) - 1
    rows = [slice(n + i * m, n + (i + 1) * m) for i in range(len(_timings(inputs)))]
    events = tuple(EventState(t, at[r], Dx[r], Du[r]) for t, r in zip(_timings(inputs), rows))
    return StepLinearization(cycle, inputs, Dx[:n], Du[:n], events)


def linearized(
    hopper: Hopper,
    x: np.ndarray,
    names: Sequence[str] = DEFAULT_INPUTS,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    *,
    backend: str | None = None,
) -> StepLinearization:
    """The inputs ``names`` with ``bounds`` (default :func:`default_bounds`), their controlled cycle
    from the section state ``x`` and the step map's linearization there (on ``backend``): what a
    law is designed on."""
    StepInputs.parse(hopper, names)  # the names, before their bounds read the model's values
    inputs = StepInputs.parse(hopper, names, default_bounds(hopper, names) if bounds is None else bounds)
    cycle = controlled_cycle(hopper, x, inputs, backend=backend)
    return linearize_step(hopper, cycle, inputs, backend=backend)


def passive_loop(hopper: Hopper, x: np.ndarray, inputs: StepInputs) -> tuple[StepLinearization, np.ndarray]:
    """No feedback: the passive gait at ``x`` with every input at the model's value and ``K = 0``
    (``A``, ``B`` are placeholders), for ``run_closed_loop`` to run the hopper open loop."""
    u0 = np.array([float(hopper.value(base_name(n))) for n in inputs.names])
    n, m = hopper.layout.section_size, len(u0)
    lin = StepLinearization(
        ControlledCycle(np.asarray(x, float), u0, float("nan"), 0), inputs, np.eye(n), np.zeros((n, m))
    )
    return lin, np.zeros((m, n))

"""Hybrid simulation: the phase table (``phases.py``) walked step after step from an apex state.

One step: descent (flight) -> touchdown (impact) -> stance -> liftoff (reset) -> ascent
(flight) -> apex. An engine walks it (``engine.py``: the Python path of ``table_walk.py``, or the
compiled core); a run with a controller goes through the one loop here, which sets the
controller's parameters at every apex for the step that follows (step-to-step feedback) and,
where the controller has them, at touchdown and at the bottom of the stance.

A fall ends the simulation and is reported in the result; it is never raised. Times in s,
lengths in m, energies in J, forces in N, impulses in N s.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hopper_pin.dynamics.terms import Dynamics
from hopper_pin.errors import InputError
from hopper_pin.hybrid.engine import Stepper
from hopper_pin.hybrid.events import Event, EventKind, Fall
from hopper_pin.hybrid.recording import Trajectory
from hopper_pin.hybrid.table_walk import TableWalk
from hopper_pin.model.layout import StateLayout
from hopper_pin.settings import DEFAULT_ATOL, DEFAULT_RTOL, check_tolerances

LEG_COLLAPSE = 0.2
"""The leg counts as collapsed below this fraction of its rest length (hip to foot centre)."""
MAX_PHASE_TIME = 5.0
"""Simulated time a phase may take before it ends in its timeout fall, s."""
MAX_PHASE_EVALUATIONS = 100_000
"""Right-hand side evaluations one phase may take (a normal phase takes a few hundred)."""


def collapsed_leg_length(hopper) -> float:
    """The hip to foot-centre distance (m) below which the leg counts as collapsed by default."""
    return LEG_COLLAPSE * hopper.rest_leg_length


@dataclass(frozen=True)
class Step:
    """One apex-to-apex step."""

    apex_before: np.ndarray
    apex_after: np.ndarray
    touchdown: Event
    liftoff: Event
    apex: Event
    flight_time: float
    """Total time in flight (descent and ascent), s."""
    stance_time: float
    min_leg_length: float
    """Minimum hip to foot-centre distance over the solver's points in stance, m."""
    min_grf_z: float | None = None
    """Minimum vertical ground reaction force in stance (N); only with ``record=True``."""
    negative_grf_time: float | None = None
    """Time in stance with ``f_z < 0`` (s); only with ``record=True``."""
    inputs: dict[str, float] = field(default_factory=dict)
    """Parameters a controller set for this step (registry names); empty in open loop."""
    injected: float = 0.0
    """Energy added by parameters changed within the step, at touchdown or at the bottom of the
    stance (J): the total energy just after each change minus just before it, summed."""

    @classmethod
    def of(
        cls, start: float, events: Sequence[Event], apex_before: np.ndarray, apex_after: np.ndarray,
        min_leg_length: float, **more,
    ) -> Step:  # fmt: skip
        """The step that began at the apex at time ``start`` (s) with the ``events`` touchdown,
        liftoff and apex; ``more`` the optional fields."""
        td, lo, ap = events
        return cls(
            apex_before, apex_after, td, lo, ap, (td.t - start) + (ap.t - lo.t), lo.t - td.t,
            min_leg_length, **more,
        )  # fmt: skip

    @property
    def impact_loss(self) -> float:
        return self.touchdown.energy_change

    @property
    def liftoff_loss(self) -> float:
        return self.liftoff.energy_change

    @property
    def period(self) -> float:
        return self.flight_time + self.stance_time


@dataclass
class Simulation:
    """Result of :func:`simulate`: apex states reached, steps, events, and the fall if any."""

    apexes: list[np.ndarray]
    steps: list[Step]
    events: list[Event]
    fall: Fall | None
    trajectory: Trajectory | None
    nfev: int
    steps_requested: int

    @property
    def success(self) -> bool:
        return self.fall is None and len(self.steps) == self.steps_requested

    @property
    def message(self) -> str:
        if self.fall is not None:
            return f"fell after {len(self.steps)} step(s): {self.fall.reason} ({self.fall.message})"
        return f"completed {len(self.steps)} step(s)"


Controller = Callable[[int, np.ndarray], Mapping[str, float]]
"""``controller(k, apex) -> {parameter: value}``: called at the ``k``-th apex crossing (``k = 0``
at the start) with the section state; the registry parameters it returns hold from then on
(until it returns them again), i.e. for step ``k + 1`` and after.

A controller may also have a method ``at_touchdown(k, y) -> {parameter: value}``, called in
step ``k`` right after the touchdown impact with the full state ``y``: the parameters it returns
hold from there on (stance, the following flight, until changed). A spring's rest changed there
changes the stored energy at once, by an amount linear in the change where the spring is loaded
(a hip spring at touchdown): that is an input that can hold the speed against the losses, which
no parameter held over a whole step from apex can (``hopper_pin.control``). The energy it adds is
``Step.injected``.

Likewise ``at_bottom(k, y)`` (an attribute that may be None: no split), called at the bottom of
the stance (the base's ``zdot`` coming up through 0, ``phases.py``) where the leg spring is near
its largest compression: a leg rest length changed there adds ``k d`` per metre (``d`` the
spring's deflection). If liftoff comes before the bottom, it is not called in that step."""


def simulate(
    dyn: Dynamics,
    apex: np.ndarray,
    steps: int = 1,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    method: str = "DOP853",
    record: bool = False,
    max_phase_time: float = MAX_PHASE_TIME,
    min_leg_length: float | None = None,
    x0: float = 0.0,
    controller: Controller | None = None,
    max_phase_evaluations: int = MAX_PHASE_EVALUATIONS,
    max_phase_seconds: float | None = None,
) -> Simulation:
    """Simulate ``steps`` apex-to-apex steps from the apex section state ``apex``.

    ``apex`` is in the order of ``dyn.layout.section_names`` (for the paper's models
    ``[z, theta, phi, xdot, thetadot, phidot]``); the full initial state has ``x = x0``,
    ``zdot = 0`` and the held joints at rest. ``rtol``/``atol`` go to solve_ivp (defaults are the
    paper's). With ``record=True`` the result carries a :class:`Trajectory` and GRF statistics.
    The leg counts as collapsed below ``min_leg_length`` (default ``0.2`` times the hip to
    foot-centre distance at rest, ``0.2 l0`` for the paper's models). ``controller`` (see
    :data:`Controller`) changes parameters between steps; the dynamics for the new values are
    built with ``type(dyn)(hopper)`` (on the compiled core: a core for the new values), and the
    held joints move to their (new) rest at that apex; the whole state carries on from step to
    step. A recorded run with a controller runs on the Python path.
    A phase that needs more than ``max_phase_evaluations`` right-hand side evaluations ends in the
    fall ``work_limit`` (absurd states: the work per call is bounded); so does one that takes more
    than ``max_phase_seconds`` of wall time, a bound that is off by default because it makes the
    result depend on the machine.
    """
    if steps < 1:
        raise InputError(f"steps must be >= 1, got {steps}")
    check_tolerances(rtol, atol)
    leg_min = collapsed_leg_length(dyn.hopper) if min_leg_length is None else min_leg_length
    limits = {"rtol": rtol, "atol": atol, "max_phase_time": max_phase_time, "leg_min": leg_min}
    engine = dyn.engine if max_phase_seconds is None and method == "DOP853" else None
    stepper = None
    if engine is not None and controller is None:
        sim = engine.simulate(apex, steps, **limits, x0=x0, max_calls=max_phase_evaluations, record=record)
        if sim is not None:
            return sim
    elif engine is not None and not record:
        stepper = engine.stepper(**limits, max_calls=max_phase_evaluations)
    if stepper is None:
        stepper = TableWalk(
            dyn, leg_min, rtol=rtol, atol=atol, method=method, record=record, max_phase_time=max_phase_time,
            max_phase_evaluations=max_phase_evaluations, max_phase_seconds=max_phase_seconds,
        )  # fmt: skip
    return run_steps(stepper, dyn.layout, apex, steps, x0, controller)


def _parts(controller: Controller | None) -> list[tuple[str | None, EventKind | None, Callable | None]]:
    """A step's parts for ``controller``: ``(start phase, the event that ends the part, the hook
    called there)``; one part (the whole step) where it has no hook within the step."""
    at_touchdown = getattr(controller, "at_touchdown", None)
    at_bottom = getattr(controller, "at_bottom", None)
    if at_touchdown is None and at_bottom is None:
        return [(None, None, None)]
    bottom = [] if at_bottom is None else [("compression", EventKind.BOTTOM, at_bottom)]
    return [(None, EventKind.TOUCHDOWN, at_touchdown), *bottom, ("stance", None, None)]


def run_steps(
    stepper: Stepper, layout: StateLayout, apex: np.ndarray, steps: int, x0: float,
    controller: Controller | None,
) -> Simulation:  # fmt: skip
    """``steps`` steps on ``stepper`` from the apex section state ``apex`` at ``x = x0`` (see
    :func:`simulate`): the controller loop, the same for every engine."""
    y = layout.full(apex, x0)
    t, inputs = 0.0, {}
    apexes, done, events, fall, nfev = [layout.section(y)], [], [], None, 0

    def merged(changes: Mapping[str, float]) -> dict[str, float]:
        """The parameters in force with a hook's or the controller's ``changes`` applied."""
        return {**inputs, **{name: float(v) for name, v in changes.items()}}

    def act(hook, k: int, event: Event) -> float:
        """Apply a hook's parameters after ``event``: the energy they add (J)."""
        nonlocal inputs, stepper
        new = merged(hook(k, event.after.copy()))
        if new == inputs:
            return 0.0
        inputs, stepper = new, stepper.with_inputs(new)
        return stepper.energy(event.after) - event.energy_after

    parts = _parts(controller)
    for k in range(steps):
        if controller is not None:
            new = merged(controller(k, apexes[-1]))
            if new != inputs:
                inputs, stepper = new, stepper.with_inputs(new)
                y = stepper.reset_held(y)
        start, injected, min_leg, mine = t, 0.0, np.inf, []
        for first, stop, hook in parts:
            part = stepper.run(first, t, y, stop)
            nfev += part.nfev
            mine.extend(part.events)
            t, y, min_leg, fall = part.t, part.y, min(min_leg, part.min_leg_length), part.fall
            if fall is not None or part.step_done:
                break
            if hook is not None:
                injected += act(hook, k, mine[-1])
        events.extend(e for e in mine if e.kind is not EventKind.BOTTOM)
        if fall is not None:
            break
        td, lo, ap = events[-3:]
        low, negative = stepper.stance_stats(td.t, lo.t)
        apexes.append(layout.section(y))
        done.append(Step.of(
            start, (td, lo, ap), apexes[-2], apexes[-1], min_leg, min_grf_z=low, negative_grf_time=negative,
            inputs=dict(inputs), injected=injected,
        ))  # fmt: skip
    return Simulation(apexes, done, events, fall, stepper.trajectory(), nfev, steps)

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
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, PhaseName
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
CONTACTS = ("bilateral", "unilateral")
"""The contact models (docs/explanation/contact.md): ``bilateral`` accepts any force in stance (the
paper's model), ``unilateral`` ends the hop as the fall ``ground_pulls`` where a stance would
start with the ground pulling."""
PULL_TOLERANCE = 1e-6
"""N: a vertical force below minus this at a stance's start is a pulling ground."""


def collapsed_leg_length(hopper) -> float:
    """The hip to foot-centre distance (m) below which the leg counts as collapsed by default."""
    return LEG_COLLAPSE * hopper.rest_leg_length


@dataclass(frozen=True)
class Work:
    """The work of one input: a parameter set to a new value at an instant of the step (``timing``
    ``apex``, ``touchdown`` or ``bottom``), the total energy just after minus just before (J)."""

    timing: str
    parameter: str
    joules: float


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
    """Least hip to foot-centre distance in stance (m): over the solver's points and the leg's
    minima located on the dense output between them."""
    min_grf_z: float | None = None
    """Minimum vertical ground reaction force in stance (N); only with ``record=True``."""
    negative_grf_time: float | None = None
    """Time in stance with ``f_z < 0`` (s); only with ``record=True``."""
    inputs: dict[str, float] = field(default_factory=dict)
    """Parameters a controller set for this step (registry names); empty in open loop."""
    start_grf_z: float | None = None
    """The least vertical ground force (N) where a stance starts: just after the impact, and
    after a controller's change at touchdown or at the bottom; only in runs with a controller or
    with unilateral contact, else None."""
    work: tuple[Work, ...] = ()
    """The work of each parameter a controller changed for this step, in order: at the apex that
    starts it, at touchdown, at the bottom of the stance."""
    start_energy: float | None = None
    """The total energy at the step's first apex before a controller's changes there (J); with
    ``work`` and the events' losses it closes the step's energy balance (:attr:`energy_residual`);
    only in runs with a controller or with unilateral contact, else None."""

    @property
    def injected(self) -> float:
        """The energy the controller's changes added in this step, net (J)."""
        return float(sum(w.joules for w in self.work))

    @property
    def energy_residual(self) -> float | None:
        """The step's energy balance, J: the energy at its last apex minus that at its first,
        minus the inputs' work and the touchdown's and liftoff's changes; what the integration of
        the phases did not conserve (None without :attr:`start_energy`)."""
        if self.start_energy is None:
            return None
        return (
            self.apex.energy_after - self.start_energy - self.injected - self.impact_loss - self.liftoff_loss
        )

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
    contact: str = "bilateral",
    inputs: Mapping[str, float] | None = None,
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
    result depend on the machine. ``contact`` (:data:`CONTACTS`) is the ground's model:
    ``"unilateral"`` ends the run in the fall ``ground_pulls`` where a stance would start with a
    negative vertical force (within the stance, the force's fall through 0 is liftoff in both).
    ``inputs`` are registry parameters in force at the start, as a controller left them in the
    step before (the held joints at their rest; a controller's changes are measured from them).
    """
    if contact not in CONTACTS:
        raise InputError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    if steps < 1:
        raise InputError(f"steps must be >= 1, got {steps}")
    check_tolerances(rtol, atol)
    leg_min = collapsed_leg_length(dyn.hopper) if min_leg_length is None else min_leg_length
    limits = {"rtol": rtol, "atol": atol, "max_phase_time": max_phase_time, "leg_min": leg_min}
    engine = dyn.engine if max_phase_seconds is None and method == "DOP853" else None
    stepper = None
    if engine is not None and controller is None and contact == "bilateral" and not inputs:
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
    return run_steps(stepper, dyn.layout, apex, steps, x0, controller, contact, inputs)


def _parts(
    controller: Controller | None, contact: str
) -> list[tuple[str | None, EventKind | None, Callable | None]]:
    """A step's parts for ``controller``: ``(start phase, the event that ends the part, the hook
    called there)``; one part (the whole step) where it has no hook within the step and the
    ``contact`` is bilateral (under unilateral contact the stance's start is checked after the
    touchdown)."""
    at_touchdown = getattr(controller, "at_touchdown", None)
    at_bottom = getattr(controller, "at_bottom", None)
    if at_touchdown is None and at_bottom is None and contact == "bilateral":
        return [(None, None, None)]
    bottom = [] if at_bottom is None else [("compression", EventKind.BOTTOM, at_bottom)]
    return [(None, EventKind.TOUCHDOWN, at_touchdown), *bottom, ("stance", None, None)]


def run_steps(
    stepper: Stepper, layout: StateLayout, apex: np.ndarray, steps: int, x0: float,
    controller: Controller | None, contact: str = "bilateral", inputs: Mapping[str, float] | None = None,
) -> Simulation:  # fmt: skip
    """``steps`` steps on ``stepper`` from the apex section state ``apex`` at ``x = x0`` (see
    :func:`simulate`): the controller loop, the same for every engine, with the ground's
    ``contact`` checked where each stance starts, from the parameters ``inputs`` in force."""
    y = layout.full(apex, x0)
    t, inputs = 0.0, {name: float(v) for name, v in (inputs or {}).items()}
    if inputs:
        stepper = stepper.with_inputs(inputs)
        y = stepper.reset_held(y)
    track = controller is not None or contact != "bilateral"
    apexes, done, events, fall, nfev = [layout.section(y)], [], [], None, 0

    def pulls(event: Event, starts: list[float]) -> Fall | None:
        """The vertical force where a stance starts after ``event``, kept in ``starts``; the fall
        ``ground_pulls`` where it is negative under unilateral contact."""
        if not track:
            return None
        force = stepper.normal_force(event.after)
        starts.append(force)
        if contact == "unilateral" and force < -PULL_TOLERANCE:
            message = f"the ground would have to pull at the start of the stance, after the {event.kind} (f_z {force:.4g} N)"
            return Fall(FallReason.GROUND_PULLS, event.t, PhaseName.STANCE, message, event.after.copy())
        return None

    def change(timing: str, changes: Mapping[str, float], y: np.ndarray) -> tuple[list[Work], np.ndarray]:
        """Set the controller's ``changes`` at ``y`` (at ``timing``) one parameter at a time: the
        work of each (the total energy just after it minus just before it, J) and the state after
        them (at the apex, the held joints moved to their new rest)."""
        nonlocal inputs, stepper
        works = []
        for name, value in changes.items():
            if inputs.get(name) == float(value):
                continue
            before = stepper.energy(y)
            inputs = {**inputs, name: float(value)}
            stepper = stepper.with_inputs(inputs)
            if timing == "apex":
                y = stepper.reset_held(y)
            works.append(Work(timing, name, stepper.energy(y) - before))
        return works, y

    parts = _parts(controller, contact)
    for k in range(steps):
        start, min_leg, mine, starts, works = t, np.inf, [], [], []
        energy = stepper.energy(y) if track else None
        if controller is not None:
            works, y = change("apex", controller(k, apexes[-1]), y)
        for first, stop, hook in parts:
            part = stepper.run(first, t, y, stop)
            nfev += part.nfev
            mine.extend(part.events)
            t, y, min_leg, fall = part.t, part.y, min(min_leg, part.min_leg_length), part.fall
            if fall is not None or part.step_done:
                break
            if hook is not None:
                works += change(str(mine[-1].kind), hook(k, mine[-1].after.copy()), mine[-1].after)[0]
            fall = pulls(mine[-1], starts)  # a stance starts here, under the inputs now in force
            if fall is not None:
                break
        events.extend(e for e in mine if e.kind is not EventKind.BOTTOM)
        if fall is not None:
            break
        td, lo, ap = events[-3:]
        low, negative = stepper.stance_stats(td.t, lo.t)
        apexes.append(layout.section(y))
        done.append(Step.of(
            start, (td, lo, ap), apexes[-2], apexes[-1], min_leg, min_grf_z=low, negative_grf_time=negative,
            inputs=dict(inputs), start_grf_z=min(starts, default=None), work=tuple(works), start_energy=energy,
        ))  # fmt: skip
    return Simulation(apexes, done, events, fall, stepper.trajectory(), nfev, steps)

"""Hybrid simulation: walk the phase table (``phases.py``) step after step from an apex state.

One step: descent (flight) -> touchdown (impact) -> stance -> liftoff (reset) -> ascent
(flight) -> apex. Each phase is integrated with :func:`scipy.integrate.solve_ivp`; its guards
are located on the dense output to the solver's accuracy. Held joints (``model/layout.py``) stay at
rest in flight and are reset there at liftoff.

A fall ends the simulation and is reported in the result; it is never raised. An optional
controller sets model parameters at every apex for the step that follows (step-to-step
feedback). Times in s, energies in J, forces in N, impulses in N s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from hopper_pin.dynamics.terms import Dynamics, state_energy
from hopper_pin.errors import InputError
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, PhaseName
from hopper_pin.hybrid.phases import Exit, Phase, hopper_system
from hopper_pin.hybrid.recording import FLIGHT, STANCE, Recorder, Trajectory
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


class _WorkLimit(Exception):
    """Internal: a phase exceeded its right-hand side evaluations."""


class _Fell(Exception):
    """Internal: a phase ended in a fall (carried to :func:`simulate`, which returns it)."""

    def __init__(self, fall: Fall) -> None:
        self.fall = fall


APEX_FALLS = {
    FallReason.NOT_FINITE: "apex state is not finite",
    FallReason.NO_TOUCHDOWN: "foot at or below the ground at apex",
}


def apex_fall(reason: FallReason, t: float, y: np.ndarray) -> Fall:
    """A fall found at an apex, before the step's descent (``reason`` in :data:`APEX_FALLS`)."""
    return Fall(reason, t, PhaseName.FLIGHT, APEX_FALLS[reason], y)


def phase_fall(
    phase: Phase,
    kind: str,
    t: float,
    y: np.ndarray,
    *,
    exit: int = 0,
    max_phase_time: float,
    max_phase_evaluations: int,
    message: str | None = None,
) -> Fall:
    """How a phase ended in a fall, worded once for the Python and the compiled paths: ``kind``
    ``"exit"`` (the phase's exit number ``exit`` was met), ``"timeout"``, ``"failed"`` (the solver
    gave up; ``message`` is its own), ``"work_limit"`` or ``"not_finite"`` (at an event)."""
    if kind == "exit":
        way = phase.exits[exit]
        return Fall(way.fall, t, phase.mode, way.message, y)
    if kind == "timeout":
        text = f"{str(phase.timeout).replace('_', ' ')} within {max_phase_time} s"
        return Fall(phase.timeout, t, phase.mode, text, y)
    if kind == "failed":
        return Fall(FallReason.INTEGRATION_FAILED, t, phase.mode, message or TOO_SMALL_STEP, y)
    if kind == "work_limit":
        text = message or f"more than {max_phase_evaluations} right-hand side evaluations in {phase.name}"
        return Fall(FallReason.WORK_LIMIT, t, phase.mode, text, y)
    return Fall(FallReason.NOT_FINITE, t, phase.mode, "state is not finite", y)


TOO_SMALL_STEP = "Required step size is less than spacing between numbers."
"""solve_ivp's message when its step size underflows (the compiled core's one failure)."""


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
    built with ``type(dyn)(hopper)``, and the held joints move to their (new) rest at that apex
    (on the compiled core: a core for the new values, ``engine/compiled.py``; recorded controlled runs
    stay here).
    A phase that needs more than ``max_phase_evaluations`` right-hand side evaluations ends in the
    fall ``work_limit`` (absurd states: the work per call is bounded); so does one that takes more
    than ``max_phase_seconds`` of wall time, a bound that is off by default because it makes the
    result depend on the machine.
    """
    if steps < 1:
        raise InputError(f"steps must be >= 1, got {steps}")
    check_tolerances(rtol, atol)
    leg_min = collapsed_leg_length(dyn.hopper) if min_leg_length is None else min_leg_length
    if dyn.engine is not None and max_phase_seconds is None and method == "DOP853":
        sim = dyn.engine.simulate(
            apex, steps, controller, rtol=rtol, atol=atol, max_phase_time=max_phase_time, leg_min=leg_min, x0=x0,
            max_calls=max_phase_evaluations, record=record,
        )  # fmt: skip
        if sim is not None:
            return sim
    walk = _TableWalk(
        dyn, leg_min, rtol=rtol, atol=atol, method=method, record=record, max_phase_time=max_phase_time,
        max_phase_evaluations=max_phase_evaluations, max_phase_seconds=max_phase_seconds,
    )  # fmt: skip
    return walk.run(apex, steps, x0, controller)


class _TableWalk:
    """The Python path of :func:`simulate`: the phase table walked step after step, each phase
    integrated by solve_ivp to its first exit. Holds what changes along the run (the dynamics a
    controller's parameters select, the recorder, the events, the evaluation count)."""

    def __init__(
        self, dyn: Dynamics, leg_min: float, *, rtol: float, atol: float, method: str, record: bool,
        max_phase_time: float, max_phase_evaluations: int, max_phase_seconds: float | None,
    ) -> None:  # fmt: skip
        self.dyn, self.base, self.leg_min = dyn, dyn.hopper, leg_min
        self.rtol, self.atol, self.method, self.record = rtol, atol, method, record
        self.max_phase_time, self.max_phase_evaluations = max_phase_time, max_phase_evaluations
        self.max_phase_seconds = max_phase_seconds
        self.limits = {"max_phase_time": max_phase_time, "max_phase_evaluations": max_phase_evaluations}
        self.system = hopper_system(dyn, leg_min)
        self.inputs: dict[str, float] = {}
        self.rec = Recorder(self.system.flows) if record else None
        self.events: list[Event] = []
        self.nfev = 0

    def run(self, apex: np.ndarray, steps: int, x0: float, controller: Controller | None) -> Simulation:
        """``steps`` steps from the apex section state ``apex`` at ``x = x0``."""
        y = self.system.section.embed(apex, x0)
        t = 0.0
        apexes = [self.system.section.project(y)]
        done: list[Step] = []
        fall = None
        try:
            for k in range(steps):
                if controller is not None:
                    y = self.at_apex(controller, k, apexes[-1], y)
                t, y, step = self.step(k, t, y, apexes[-1], controller)
                done.append(step)
                apexes.append(step.apex_after)
                self.log(step.apex, FLIGHT)
        except _Fell as fell:
            fall = fell.fall
        trajectory = self.rec.finish() if self.rec is not None else None
        return Simulation(apexes, done, self.events, fall, trajectory, self.nfev, steps)

    def phase(self, phase: Phase, y0: np.ndarray, t0: float) -> tuple[float, np.ndarray, object, Exit]:
        """Integrate one phase to an exit that is not a fall: ``(t, y, solution, exit)``, or raise
        _Fell."""
        calls = 0
        deadline = None if self.max_phase_seconds is None else time.monotonic() + self.max_phase_seconds

        def flow(t: float, y: np.ndarray) -> np.ndarray:
            nonlocal calls
            calls += 1
            if calls > self.max_phase_evaluations or (deadline is not None and time.monotonic() > deadline):
                raise _WorkLimit
            return phase.flow(t, y)

        limits = self.limits
        try:
            sol = solve_ivp(
                flow,
                (t0, t0 + self.max_phase_time),
                y0,
                method=self.method,
                rtol=self.rtol,
                atol=self.atol,
                events=phase.guards,
                dense_output=self.record,
            )
        except _WorkLimit:
            self.nfev += calls
            message = None
            if calls <= self.max_phase_evaluations:
                message = f"more than {self.max_phase_seconds:g} s of wall time in {phase.name}"
            raise _Fell(phase_fall(phase, "work_limit", t0, y0, **limits, message=message)) from None
        self.nfev += sol.nfev
        if self.rec is not None:
            self.rec.add(STANCE if phase.mode is PhaseName.STANCE else FLIGHT, sol)
        if sol.status == -1:
            raise _Fell(phase_fall(phase, "failed", t0, y0, **limits, message=sol.message))
        for i, (way, te, ye) in enumerate(zip(phase.exits, sol.t_events, sol.y_events)):
            if len(te):
                t_hit, y_hit = float(te[0]), ye[0].copy()
                if not np.all(np.isfinite(y_hit)):
                    raise _Fell(phase_fall(phase, "not_finite", t_hit, y_hit, **limits))
                if way.fall is None:
                    return t_hit, y_hit, sol, way
                raise _Fell(phase_fall(phase, "exit", t_hit, y_hit, exit=i, **limits))
        raise _Fell(phase_fall(phase, "timeout", float(sol.t[-1]), sol.y[:, -1], **limits))

    def log(self, event: Event, next_phase: int) -> None:
        """Keep an event, and its state after the reset as the next phase's first sample."""
        self.events.append(event)
        if self.rec is not None:
            self.rec.jump(event.t, event.after, next_phase)

    def merged(self, changes: Mapping[str, float]) -> dict[str, float]:
        """The parameters in force with a hook's ``changes`` (registry name -> value) applied."""
        return {**self.inputs, **{name: float(v) for name, v in changes.items()}}

    def select(self, new: dict[str, float]) -> bool:
        """Run on the model with the parameters ``new`` from here on; whether they changed."""
        if new == self.inputs:
            return False
        self.inputs = new
        self.dyn = type(self.dyn)(self.base.with_parameters(new))
        self.system = hopper_system(self.dyn, self.leg_min)
        if self.rec is not None:
            self.rec.flows = self.system.flows
        return True

    def at_apex(self, controller: Controller, k: int, apex: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The controller's parameters for step ``k`` set at its apex, the held joints moved to
        their (new) rest: the state to go on from."""
        if self.select(self.merged(controller(k, apex))):
            return self.dyn.layout.reset_held(y)
        return y

    def act(self, hook, k: int, y_now: np.ndarray) -> float:
        """Apply a within-step hook's parameters at ``y_now``: the energy they add (J)."""
        new = self.merged(hook(k, y_now))
        if new == self.inputs:
            return 0.0
        before = state_energy(self.dyn, y_now)
        self.select(new)
        return state_energy(self.dyn, y_now) - before

    def step(
        self, k: int, t: float, y: np.ndarray, apex: np.ndarray, controller: Controller | None
    ) -> tuple[float, np.ndarray, Step]:
        """Step ``k`` from the apex state ``y`` at time ``t``: ``(t, y)`` at the next apex and the
        step's record (its apex event not yet logged)."""
        start = t
        if not np.all(np.isfinite(y)):
            raise _Fell(apex_fall(FallReason.NOT_FINITE, t, y))
        if self.system.touchdown.value(y) <= 0.0:
            raise _Fell(apex_fall(FallReason.NO_TOUCHDOWN, t, y))
        descent = self.system.phases[0]
        t_td, y_minus, _, _ = self.phase(descent, y, t)
        y_plus, impulse = descent.transition.reset.apply(y_minus)
        dyn = self.dyn
        td = Event(
            EventKind.TOUCHDOWN,
            t_td,
            y_minus,
            y_plus,
            state_energy(dyn, y_minus),
            state_energy(dyn, y_plus),
            impulse,
        )
        self.log(td, STANCE)
        injected = 0.0
        at_touchdown = getattr(controller, "at_touchdown", None)
        if at_touchdown is not None:
            injected += self.act(at_touchdown, k, y_plus)
        injected, t_lo, y_lo, stance_sols = self.stance(controller, k, t_td, y_plus, injected)
        dyn, system = self.dyn, self.system
        stance, ascent = system.phase("stance"), system.phase("ascent")
        y_reset, _ = stance.transition.reset.apply(y_lo)
        lo = Event(
            EventKind.LIFTOFF, t_lo, y_lo, y_reset, state_energy(dyn, y_lo), state_energy(dyn, y_reset)
        )
        self.log(lo, FLIGHT)
        t, y, _, _ = self.phase(ascent, y_reset, t_lo)
        e_apex = state_energy(dyn, y)
        stats = self.rec.stance_stats(t_td, t_lo) if self.rec is not None else (None, None)
        leg = system.flows.leg_length
        step = Step(
            apex_before=apex,
            apex_after=system.section.project(y),
            touchdown=td,
            liftoff=lo,
            apex=Event(EventKind.APEX, t, y, y, e_apex, e_apex),
            flight_time=(t_td - start) + (t - t_lo),
            stance_time=t_lo - t_td,
            min_leg_length=min(
                min(leg(p) for sol in stance_sols for p in np.ascontiguousarray(sol.y.T)), leg(y_lo)
            ),
            min_grf_z=stats[0],
            negative_grf_time=stats[1],
            inputs=dict(self.inputs),
            injected=injected,
        )
        return t, y, step

    def stance(
        self, controller: Controller | None, k: int, t_td: float, y_plus: np.ndarray, injected: float
    ) -> tuple[float, float, np.ndarray, list]:
        """The stance from touchdown to liftoff, split at its bottom where the controller acts
        there: ``(energy injected so far, J; liftoff time; state at liftoff; the solutions)``."""
        at_bottom = getattr(controller, "at_bottom", None)
        t_st, y_st, stance_sols, way = t_td, y_plus, [], None
        if at_bottom is not None:
            t_st, y_st, sol, way = self.phase(self.system.phase("compression"), y_plus, t_td)
            stance_sols.append(sol)
            if way.event is EventKind.BOTTOM:
                injected += self.act(at_bottom, k, y_st)
        if way is not None and way.event is EventKind.LIFTOFF:
            return injected, t_st, y_st, stance_sols
        t_lo, y_lo, sol, _ = self.phase(
            self.system.phase("stance"), y_st, t_st
        )  # the hooks may have changed it
        stance_sols.append(sol)
        return injected, t_lo, y_lo, stance_sols

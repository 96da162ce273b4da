"""The Python engine: the phase table (``phases.py``) walked phase by phase, each phase integrated
as :func:`scipy.integrate.solve_ivp` does (``phase_solver.py``) to its first exit, whose guard is
located on the dense output to the solver's accuracy. Held joints (``model/layout.py``) stay at rest in flight and
are reset there at liftoff. A fall ends the walk and is returned, never raised. Times in s,
energies in J.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from hopper_pin.dynamics.terms import Dynamics, state_energy
from hopper_pin.hybrid.engine import Part
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, PhaseName
from hopper_pin.hybrid.phase_solver import solve_phase
from hopper_pin.hybrid.phases import Exit, Phase, hopper_system
from hopper_pin.hybrid.recording import FLIGHT, STANCE, Recorder, Trajectory

TOO_SMALL_STEP = "Required step size is less than spacing between numbers."
"""solve_ivp's message when its step size underflows (the compiled core's one failure)."""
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


class _WorkLimit(Exception):
    """Internal: a phase exceeded its right-hand side evaluations."""


class _Fell(Exception):
    """Internal: a phase ended in a fall (carried to :meth:`TableWalk.run`, which returns it)."""

    def __init__(self, fall: Fall) -> None:
        self.fall = fall


class TableWalk:
    """The Python path's :class:`~hopper_pin.hybrid.engine.Stepper` of one model: the phases
    integrated by solve_ivp (``method``, ``rtol``, ``atol``), each within ``max_phase_time`` (s),
    ``max_phase_evaluations`` right-hand sides and, where given, ``max_phase_seconds`` of wall
    time; the leg counts as collapsed below ``leg_min`` (m). With ``record=True`` it keeps the
    trajectory of everything it runs (one recorder shared by the models of a controller)."""

    def __init__(
        self, dyn: Dynamics, leg_min: float, *, rtol: float, atol: float, method: str, record: bool,
        max_phase_time: float, max_phase_evaluations: int, max_phase_seconds: float | None,
    ) -> None:  # fmt: skip
        self.dyn, self.base, self.leg_min = dyn, dyn.hopper, leg_min
        self.rtol, self.atol, self.method = rtol, atol, method
        self.max_phase_time, self.max_phase_evaluations = max_phase_time, max_phase_evaluations
        self.max_phase_seconds = max_phase_seconds
        self.limits = {"max_phase_time": max_phase_time, "max_phase_evaluations": max_phase_evaluations}
        self.system = hopper_system(dyn, leg_min)
        self.rec = Recorder(self.system.flows) if record else None

    def with_inputs(self, values: Mapping[str, float]) -> TableWalk:
        """The walk of the base model with the registry parameters ``values`` (the same recorder)."""
        other = object.__new__(TableWalk)
        other.__dict__.update(self.__dict__)
        other.dyn = type(self.dyn)(self.base.with_parameters(dict(values)))
        other.system = hopper_system(other.dyn, self.leg_min)
        if self.rec is not None:
            self.rec.flows = other.system.flows
        return other

    def energy(self, y: np.ndarray) -> float:
        return state_energy(self.dyn, y)

    def reset_held(self, y: np.ndarray) -> np.ndarray:
        return self.dyn.layout.reset_held(y)

    def normal_force(self, y: np.ndarray) -> float:
        return float(self.system.flows.stance(np.ascontiguousarray(y))[1][1])

    def stance_stats(self, t0: float, t1: float) -> tuple[float | None, float | None]:
        return self.rec.stance_stats(t0, t1) if self.rec is not None else (None, None)

    def trajectory(self) -> Trajectory | None:
        return self.rec.finish() if self.rec is not None else None

    def run(self, start: str | None, t: float, y: np.ndarray, stop: EventKind | None) -> Part:
        """From the phase ``start`` (None: the first, after the checks at the apex) at ``(t, y)``
        to the section, just after the event ``stop``, or a fall."""
        system, events, min_leg, self.nfev = self.system, [], np.inf, 0
        phase = system.phases[0] if start is None else system.phase(start)
        try:
            if start is None:
                if not np.all(np.isfinite(y)):
                    raise _Fell(apex_fall(FallReason.NOT_FINITE, t, y))
                if phase.transition.guard.value(y) <= 0.0:
                    raise _Fell(apex_fall(FallReason.NO_TOUCHDOWN, t, y))
            while True:
                t, y_minus, sol, way = self.phase(phase, y, t)
                if phase.mode is PhaseName.STANCE:
                    leg = system.flows.leg_length
                    points = np.ascontiguousarray(sol.y.T)
                    min_leg = min(
                        min_leg, *(leg(p) for p in points), leg(y_minus), *(leg(p) for p in sol.lows)
                    )
                y, impulse = way.reset.apply(y_minus) if way.reset is not None else (y_minus, None)
                events.append(Event(way.event, t, y_minus, y, self.energy(y_minus), self.energy(y), impulse))
                if self.rec is not None and (way.reset is not None or way.ends_step):
                    self.rec.jump(t, y, FLIGHT if way.ends_step else self.mode(way))
                if way.event is stop or way.ends_step:
                    return Part(tuple(events), t, y, min_leg, None, self.nfev, way.ends_step)
                phase = system.phase(way.to)
        except _Fell as fell:
            return Part(tuple(events), t, y, min_leg, fell.fall, self.nfev, False)

    def mode(self, way: Exit) -> int:
        """The recorder's code of the mode the exit ``way`` leads to."""
        return STANCE if self.system.phase(way.to).mode is PhaseName.STANCE else FLIGHT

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
            sol = solve_phase(
                flow, t0, y0, t0 + self.max_phase_time, phase.guards, method=self.method, rtol=self.rtol,
                atol=self.atol, dense=self.rec is not None,
            )  # fmt: skip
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
        if sol.exit is not None:
            way, t_hit, y_hit = phase.exits[sol.exit], float(sol.t_exit), sol.y_exit
            if not np.all(np.isfinite(y_hit)):
                raise _Fell(phase_fall(phase, "not_finite", t_hit, y_hit, **limits))
            if way.fall is None:
                return t_hit, y_hit, sol, way
            raise _Fell(phase_fall(phase, "exit", t_hit, y_hit, exit=sol.exit, **limits))
        raise _Fell(phase_fall(phase, "timeout", float(sol.t[-1]), sol.y[:, -1], **limits))

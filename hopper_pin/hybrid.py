"""Hybrid simulation: flight -> touchdown (impact) -> stance -> liftoff (reset) -> flight -> apex.

Each phase is integrated with :func:`scipy.integrate.solve_ivp`; events are located on its dense
output to the solver's accuracy. Guards (docs/conventions.md):

* touchdown: foot height crosses 0 going down (the sphere's centre crosses ``r``);
* liftoff: the vertical ground reaction force ``f_z`` crosses 0 going down;
* apex: ``zdot`` crosses 0 going down, in flight;
* falls: the trunk (the base's ``z``) or the hip reaching the ground, the leg (hip to foot
  centre) collapsing below ``min_leg_length``, no touchdown / liftoff / apex within
  ``max_phase_time``, a state that is not finite.

Held joints (``state.py``) stay at rest in flight and are reset there at liftoff.

A fall ends the simulation and is reported in the result; it is never raised.
Times in s, energies in J, forces in N, impulses in N s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .dynamics import Dynamics, energy, impact, spring_forces, stance_solution
from .state import Z

FLIGHT, STANCE = 0, 1
PHASE_NAMES = ("flight", "stance")
FALL_REASONS = (
    "trunk_on_ground",
    "hip_on_ground",
    "leg_collapsed",
    "no_touchdown",
    "no_liftoff",
    "no_apex",
    "not_finite",
    "integration_failed",
)
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-10


@dataclass(frozen=True)
class Guard:
    """An event surface ``fn(y) = 0`` crossed in ``direction`` (solve_ivp's event protocol)."""

    name: str
    fn: Callable[[np.ndarray], float]
    direction: float = 0.0
    terminal: bool = True

    def __call__(self, t: float, y: np.ndarray) -> float:
        return self.fn(y)


@dataclass(frozen=True)
class Event:
    """A discrete event with the full state (2n,) just before and just after its reset."""

    kind: str
    t: float
    before: np.ndarray
    after: np.ndarray
    energy_before: float
    energy_after: float
    impulse: np.ndarray | None = None
    """Touchdown only: contact impulse ``Lambda`` (N s) in x and z."""

    @property
    def energy_change(self) -> float:
        """``energy_after - energy_before`` (J); never positive for touchdown and liftoff."""
        return self.energy_after - self.energy_before


@dataclass(frozen=True)
class Fall:
    """Why and when a simulation ended early."""

    reason: str
    t: float
    phase: str
    message: str
    state: np.ndarray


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
class Trajectory:
    """Samples of the hybrid trajectory; states at events appear twice (before and after).

    ``t`` (N,), ``y`` (N, 2n) full states, ``phase`` (N,) 0 flight / 1 stance, ``grf`` (N, 2)
    ground reaction force (zero in flight), ``energy`` (N,) total energy. ``segments`` keeps each
    phase's dense output ``(phase, t0, t1, OdeSolution)`` for resampling.
    """

    t: np.ndarray
    y: np.ndarray
    phase: np.ndarray
    grf: np.ndarray
    energy: np.ndarray
    segments: list[tuple[int, float, float, object]] = field(repr=False)

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (len(times), 2n) and phases at ``times`` from the dense output."""
        times = np.asarray(times, dtype=float)
        ys = np.empty((len(times), self.y.shape[1]))
        phases = np.empty(len(times), dtype=int)
        for i, t in enumerate(times):
            for phase, t0, t1, sol in self.segments:
                if t <= t1 or (phase, t0, t1, sol) == self.segments[-1]:
                    ys[i] = sol(min(max(t, t0), t1))
                    phases[i] = phase
                    break
        return ys, phases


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


class _Fell(Exception):
    """Internal: a phase ended in a fall (carried to :func:`simulate`, which returns it)."""

    def __init__(self, fall: Fall) -> None:
        self.fall = fall


class _Flows:
    """Right-hand sides and guards of both phases for one model (one-entry caches for the KKT
    solve and the kinematics, shared by the guards evaluated at one state)."""

    def __init__(self, dyn: Dynamics, min_leg_length: float) -> None:
        self.dyn = dyn
        layout = dyn.layout
        self.nq = layout.nq
        self.held = list(layout.held)
        self._key: bytes | None = None
        self._value: tuple[np.ndarray, np.ndarray] | None = None
        self._kin_key: bytes | None = None
        self._kin: tuple[np.ndarray, np.ndarray] | None = None
        r = dyn.hopper.foot.radius
        zdot = layout.zdot
        self.touchdown = Guard("touchdown", lambda y: self.kinematics(y)[1][1] - r, -1.0)
        self.liftoff = Guard("liftoff", lambda y: self.stance(y)[1][1], -1.0)
        self.apex = Guard("apex", lambda y: y[zdot], -1.0)
        self.trunk_on_ground = Guard("trunk_on_ground", lambda y: y[Z], -1.0)
        self.hip_on_ground = Guard("hip_on_ground", lambda y: self.kinematics(y)[0][1], -1.0)
        self.leg_collapsed = Guard("leg_collapsed", lambda y: self.leg_length(y) - min_leg_length, -1.0)

    def kinematics(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip and foot-centre positions at ``y``."""
        key = y.tobytes()
        if key != self._kin_key:
            self._kin = self.dyn.hip_and_foot(y[: self.nq])
            self._kin_key = key
        return self._kin  # type: ignore[return-value]

    def leg_length(self, y: np.ndarray) -> float:
        hip, foot = self.kinematics(y)
        return float(np.hypot(*(foot - hip)))

    def stance(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(qdd, lambda)`` in stance at ``y``."""
        key = y.tobytes()
        if key != self._key:
            self._value = stance_solution(self.dyn, y[: self.nq], y[self.nq :])
            self._key = key
        return self._value  # type: ignore[return-value]

    def stance_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate((y[self.nq :], self.stance(y)[0]))

    def flight_rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        q, v = y[: self.nq], y[self.nq :]
        qdd = self.dyn.flight_qdd(q, v, spring_forces(self.dyn, q))
        v = v.copy()
        v[self.held] = 0.0
        return np.concatenate((v, qdd))


def _energy(dyn: Dynamics, y: np.ndarray) -> float:
    n = dyn.layout.nq
    return energy(dyn, y[:n], y[n:]).total


def simulate(
    dyn: Dynamics,
    apex: np.ndarray,
    steps: int = 1,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    method: str = "DOP853",
    record: bool = False,
    max_phase_time: float = 5.0,
    min_leg_length: float | None = None,
    x0: float = 0.0,
) -> Simulation:
    """Simulate ``steps`` apex-to-apex steps from the apex section state ``apex``.

    ``apex`` is in the order of ``dyn.layout.section_names`` (for the paper's models
    ``[z, theta, phi, xdot, thetadot, phidot]``); the full initial state has ``x = x0``,
    ``zdot = 0`` and the held joints at rest. ``rtol``/``atol`` go to solve_ivp (defaults are the
    paper's). With ``record=True`` the result carries a :class:`Trajectory` and GRF statistics.
    The leg counts as collapsed below ``min_leg_length`` (default ``0.2`` times the hip to
    foot-centre distance at rest, ``0.2 l0`` for the paper's models).
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"rtol and atol must be positive, got rtol={rtol}, atol={atol}")
    layout = dyn.layout
    n = layout.nq
    rest_leg = dyn.hopper.rest_leg_length
    flows = _Flows(dyn, 0.2 * rest_leg if min_leg_length is None else min_leg_length)
    y = layout.full(apex, x0)
    t = 0.0
    apexes = [layout.section(y)]
    done: list[Step] = []
    events: list[Event] = []
    rec = _Recorder(dyn, flows) if record else None
    nfev = 0

    def run(
        phase: int, rhs, y0: np.ndarray, t0: float, guards: tuple[Guard, ...], timeout: str, renames=None
    ):
        """Integrate one phase to its first terminal event: ``(t, y, solution)``, or raise _Fell."""
        nonlocal nfev
        sol = solve_ivp(
            rhs,
            (t0, t0 + max_phase_time),
            y0,
            method=method,
            rtol=rtol,
            atol=atol,
            events=guards,
            dense_output=record,
        )
        nfev += sol.nfev
        if rec is not None:
            rec.add(phase, sol)
        where = PHASE_NAMES[phase]
        if sol.status == -1:
            raise _Fell(Fall("integration_failed", t0, where, sol.message, y0))
        for guard, te, ye in zip(guards, sol.t_events, sol.y_events):
            if guard.terminal and len(te):
                t_hit, y_hit = float(te[0]), ye[0].copy()
                if not np.all(np.isfinite(y_hit)):
                    raise _Fell(Fall("not_finite", t_hit, where, "state is not finite", y_hit))
                if guard is guards[0]:
                    return t_hit, y_hit, sol
                reason, message = (renames or {}).get(
                    guard.name, (guard.name, f"{guard.name.replace('_', ' ')} in {where}")
                )
                raise _Fell(Fall(reason, t_hit, where, message, y_hit))
        raise _Fell(
            Fall(
                timeout,
                float(sol.t[-1]),
                where,
                f"{timeout.replace('_', ' ')} within {max_phase_time} s",
                sol.y[:, -1],
            )
        )

    def log(event: Event, next_phase: int) -> None:
        """Keep an event, and its state after the reset as the next phase's first sample."""
        events.append(event)
        if rec is not None:
            rec.jump(event.t, event.after, next_phase)

    falls = (flows.trunk_on_ground, flows.hip_on_ground)
    try:
        for _ in range(steps):
            start = t
            if not np.all(np.isfinite(y)):
                raise _Fell(Fall("not_finite", t, PHASE_NAMES[FLIGHT], "apex state is not finite", y))
            if flows.touchdown.fn(y) <= 0.0:
                raise _Fell(
                    Fall("no_touchdown", t, PHASE_NAMES[FLIGHT], "foot at or below the ground at apex", y)
                )
            t_td, y_minus, _ = run(FLIGHT, flows.flight_rhs, y, t, (flows.touchdown, *falls), "no_touchdown")
            q = y_minus[:n]
            M, _, J, _ = dyn.stance_terms(q, y_minus[n:])
            v_plus, impulse = impact(M, J, y_minus[n:])
            y_plus = np.concatenate((q, v_plus))
            td = Event(
                "touchdown", t_td, y_minus, y_plus, _energy(dyn, y_minus), _energy(dyn, y_plus), impulse
            )
            log(td, STANCE)
            t_lo, y_lo, stance_sol = run(
                STANCE,
                flows.stance_rhs,
                y_plus,
                t_td,
                (flows.liftoff, flows.leg_collapsed, *falls),
                "no_liftoff",
            )
            y_reset = layout.reset_held(y_lo)
            lo = Event("liftoff", t_lo, y_lo, y_reset, _energy(dyn, y_lo), _energy(dyn, y_reset))
            log(lo, FLIGHT)
            again = {"touchdown": ("no_apex", "touchdown again before the apex")}
            t, y, _ = run(
                FLIGHT,
                flows.flight_rhs,
                y_reset,
                t_lo,
                (flows.apex, flows.touchdown, *falls),
                "no_apex",
                again,
            )
            e_apex = _energy(dyn, y)
            ap = Event("apex", t, y, y, e_apex, e_apex)
            stats = rec.stance_stats(t_td, t_lo) if rec is not None else (None, None)
            done.append(
                Step(
                    apex_before=apexes[-1],
                    apex_after=layout.section(y),
                    touchdown=td,
                    liftoff=lo,
                    apex=ap,
                    flight_time=(t_td - start) + (t - t_lo),
                    stance_time=t_lo - t_td,
                    min_leg_length=min(
                        min(flows.leg_length(p) for p in np.ascontiguousarray(stance_sol.y.T)),
                        flows.leg_length(y_lo),
                    ),
                    min_grf_z=stats[0],
                    negative_grf_time=stats[1],
                )
            )
            apexes.append(layout.section(y))
            log(ap, FLIGHT)
    except _Fell as fell:
        return Simulation(apexes, done, events, fell.fall, rec.finish() if rec else None, nfev, steps)
    return Simulation(apexes, done, events, None, rec.finish() if rec else None, nfev, steps)


class _Recorder:
    """Collects the trajectory of a recorded simulation."""

    SAMPLES_PER_STEP = 8

    def __init__(self, dyn: Dynamics, flows: _Flows) -> None:
        self.dyn, self.flows = dyn, flows
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.phase: list[int] = []
        self.segments: list[tuple[int, float, float, object]] = []

    def add(self, phase: int, sol) -> None:
        ts = sol.t
        if sol.sol is not None and len(ts) > 1:
            fine = np.linspace(0.0, 1.0, self.SAMPLES_PER_STEP, endpoint=False)
            ts = np.concatenate([a + (b - a) * fine for a, b in zip(ts[:-1], ts[1:])])
            t_last = sol.t[-1]  # the terminal event's time, where solve_ivp stops
            ts = np.append(ts, t_last)
            ys = sol.sol(ts).T
            self.segments.append((phase, float(sol.t[0]), float(t_last), sol.sol))
        else:
            ys = sol.y.T
        self.t.extend(ts)
        self.y.extend(ys)
        self.phase.extend([phase] * len(ts))

    def jump(self, t: float, y: np.ndarray, phase: int) -> None:
        self.t.append(t)
        self.y.append(y.copy())
        self.phase.append(phase)

    def _grf(self, y: np.ndarray, phase: int) -> np.ndarray:
        return self.flows.stance(np.ascontiguousarray(y))[1] if phase == STANCE else np.zeros(2)

    def stance_stats(self, t0: float, t1: float) -> tuple[float, float]:
        """Minimum ``f_z`` before liftoff (where it is 0 by the guard) and time with ``f_z < 0``."""
        ts = np.array(self.t)
        idx = [i for i in range(len(ts)) if self.phase[i] == STANCE and t0 <= ts[i] < t1]
        fz = np.array([self._grf(self.y[i], STANCE)[1] for i in idx] + [0.0])
        tt = np.append(ts[idx], t1)
        a, b, dt = fz[:-1], fz[1:], np.diff(tt)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(
                (a < 0) & (b < 0),
                1.0,
                np.where(a < 0, a / (a - b), np.where(b < 0, b / (b - a), 0.0)),
            )
        return float(fz[:-1].min()), float(np.sum(dt * frac))

    def finish(self) -> Trajectory:
        y = np.array(self.y).reshape(len(self.y), -1)
        phase = np.array(self.phase, dtype=int)
        grf = np.array([self._grf(yi, p) for yi, p in zip(y, phase)]) if len(y) else np.zeros((0, 2))
        e = np.array([_energy(self.dyn, yi) for yi in y])
        return Trajectory(np.array(self.t), y, phase, grf, e, self.segments)

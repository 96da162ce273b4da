"""The hybrid system of a hopper as a table: one step is descent -> stance -> ascent.

Each :class:`Phase` has a flow (the right-hand side ``dy/dt``) and its exits, each a guard with
either the event, the reset applied there and the phase it leads to (or the section, where the
step ends), or the fall it means. The first exit is the phase's transition along the step; the
compression's second (liftoff) leads on too. Guards (docs/conventions.md):

* descent (flight): touchdown when the foot's sphere centre comes down to height ``r``
  (-> impact reset -> stance); the trunk (the base's ``z``) or the hip reaching the ground;
* stance: liftoff when the vertical ground force ``f_z`` comes down to 0 (-> liftoff reset ->
  ascent); the leg (hip to foot centre) collapsing below ``min_leg_length`` (also where it dips
  below and comes back between two solver points: its minima are located on the dense output);
  trunk, hip;
* ascent (flight): the apex ``zdot = 0`` going down (the section: the step ends); touchdown
  before the apex (a fall, ``no_apex``); trunk, hip.

A controller that acts at the bottom of the stance (``hybrid.Controller``) splits the stance in
two: the *compression* runs from touchdown to the bottom, the base's ``zdot`` coming up through 0
(the trunk's lowest point, near the leg spring's largest compression), or to liftoff if that
comes first; the stance phase goes on from there.

A phase that meets none of its guards within the time limit ends in its ``timeout`` fall.

The table is data: each exit names the phase it leads to (or the section, or a fall), so that
every engine walks the same table (the compiled core gets it as codes, ``engine/compiled.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hopper_pin.dynamics.terms import Dynamics, spring_forces, stance_solution
from hopper_pin.hybrid.events import EventKind, FallReason, PhaseName
from hopper_pin.hybrid.guards import Guard, coordinate_guard
from hopper_pin.hybrid.resets import ImpactReset, LiftoffReset
from hopper_pin.model.layout import Z

RATE_STEP = 1e-6
"""Step (s) of the central difference of the leg's rate, divided by ``max(1, |v|_inf)``."""


class PhaseDynamics:
    """Right-hand sides of flight and stance for one model, with one-entry caches of the KKT
    solve and the kinematics (the guards evaluated at one state share them)."""

    def __init__(self, dyn: Dynamics) -> None:
        self.dyn = dyn
        self.nq = dyn.layout.nq
        self.held = list(dyn.layout.held)
        self._key: bytes | None = None
        self._value: tuple[np.ndarray, np.ndarray] | None = None
        self._kin_key: bytes | None = None
        self._kin: tuple[np.ndarray, np.ndarray] | None = None

    def kinematics(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip and foot-centre positions (x, z) at ``y``, m."""
        key = y.tobytes()
        if key != self._kin_key:
            self._kin = self.dyn.hip_and_foot(y[: self.nq])
            self._kin_key = key
        return self._kin  # type: ignore[return-value]

    def leg_length(self, y: np.ndarray) -> float:
        """Hip to foot-centre distance, m."""
        hip, foot = self.kinematics(y)
        return float(np.hypot(*(foot - hip)))

    def leg_rate(self, y: np.ndarray) -> float:
        """``d/dt`` of the leg's length along the velocity at ``y`` (m/s), by a central
        difference of the positions along ``v`` (as the compiled core takes it)."""
        q, v = y[: self.nq], y[self.nq :]
        h = RATE_STEP / max(1.0, float(np.max(np.abs(v))))
        up, down = y.copy(), y.copy()
        up[: self.nq] = q + h * v
        down[: self.nq] = q - h * v
        return (self.leg_length(up) - self.leg_length(down)) / (2.0 * h)

    def stance(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(qdd, lambda)`` in stance at ``y``: accelerations and ground force (N)."""
        key = y.tobytes()
        if key != self._key:
            self._value = stance_solution(self.dyn, y[: self.nq], y[self.nq :])
            self._key = key
        return self._value  # type: ignore[return-value]

    def stance_flow(self, t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate((y[self.nq :], self.stance(y)[0]))

    def flight_flow(self, t: float, y: np.ndarray) -> np.ndarray:
        q, v = y[: self.nq], y[self.nq :]
        qdd = self.dyn.flight_qdd(q, v, spring_forces(self.dyn, q))
        v = v.copy()
        v[self.held] = 0.0
        return np.concatenate((v, qdd))


@dataclass(frozen=True)
class Exit:
    """A way out of a phase: its guard, and either the event with its reset or a fall."""

    guard: Guard
    event: EventKind | None = None
    reset: ImpactReset | LiftoffReset | None = None
    fall: FallReason | None = None
    message: str = ""
    to: str | None = None
    """The name of the phase this exit leads to; None at the section (the step ends) or a fall."""

    @property
    def ends_step(self) -> bool:
        """Whether this exit is the section: the step ends there."""
        return self.fall is None and self.to is None


@dataclass(frozen=True)
class Phase:
    """One phase of a step: its mode (flight or stance), flow and exits (the transition along the
    step first; an exit is a fall exactly where its ``fall`` is set)."""

    name: str
    mode: PhaseName
    flow: Callable[[float, np.ndarray], np.ndarray]
    exits: tuple[Exit, ...]
    timeout: FallReason

    @property
    def guards(self) -> tuple[Guard, ...]:
        return tuple(e.guard for e in self.exits)

    @property
    def transition(self) -> Exit:
        return self.exits[0]


@dataclass(frozen=True)
class HybridSystem:
    """The phases of a step (the first starts it at the apex section, ``model/layout.py``; the
    exits say what follows) and the flows behind them."""

    phases: tuple[Phase, ...]
    flows: PhaseDynamics

    @property
    def touchdown(self) -> Guard:
        """The first phase's transition guard, touchdown (also checked at the apex: the foot must
        be above the ground)."""
        return self.phases[0].transition.guard

    def index(self, name: str) -> int:
        """The position of the phase ``name`` in :attr:`phases`."""
        return [p.name for p in self.phases].index(name)

    def phase(self, name: str) -> Phase:
        """The phase ``name``."""
        return self.phases[self.index(name)]

    @property
    def step(self) -> tuple[Phase, ...]:
        """The phases of one step without falls: from the first along each transition to the
        section."""
        out = [self.phases[0]]
        while out[-1].transition.to is not None:
            out.append(self.phase(out[-1].transition.to))
        return tuple(out)


def hopper_system(dyn: Dynamics, min_leg_length: float) -> HybridSystem:
    """The table of a hopper's step; the leg counts as collapsed below ``min_leg_length`` (m)."""
    flows = PhaseDynamics(dyn)
    r = dyn.hopper.foot.radius
    touchdown = Guard("touchdown", lambda y: flows.kinematics(y)[1][1] - r)
    liftoff = Guard("liftoff", lambda y: flows.stance(y)[1][1])
    trunk = Guard("trunk_on_ground", lambda y: y[Z])
    hip = Guard("hip_on_ground", lambda y: flows.kinematics(y)[0][1])
    collapse = Guard("leg_collapsed", lambda y: flows.leg_length(y) - min_leg_length, rate=flows.leg_rate)
    zdot = dyn.layout.zdot
    apex = coordinate_guard("apex", zdot, 2 * dyn.layout.nq)
    up = np.zeros(2 * dyn.layout.nq)
    up[zdot] = -1.0
    bottom = Guard("bottom", lambda y: -y[zdot], -1.0, lambda y: up.copy())

    def falls(phase: str, *guards: Guard) -> tuple[Exit, ...]:
        return tuple(
            Exit(g, fall=FallReason(g.name), message=f"{g.name.replace('_', ' ')} in {phase}") for g in guards
        )

    descent = Phase(
        "descent",
        PhaseName.FLIGHT,
        flows.flight_flow,
        (Exit(touchdown, EventKind.TOUCHDOWN, ImpactReset(dyn), to="stance"), *falls("flight", trunk, hip)),
        FallReason.NO_TOUCHDOWN,
    )
    lift = Exit(liftoff, EventKind.LIFTOFF, LiftoffReset(dyn.layout), to="ascent")
    stance = Phase(
        "stance",
        PhaseName.STANCE,
        flows.stance_flow,
        (lift, *falls("stance", collapse, trunk, hip)),
        FallReason.NO_LIFTOFF,
    )
    compression = Phase(
        "compression",
        PhaseName.STANCE,
        flows.stance_flow,
        (Exit(bottom, EventKind.BOTTOM, to="stance"), lift, *falls("stance", collapse, trunk, hip)),
        FallReason.NO_LIFTOFF,
    )
    again = Exit(touchdown, fall=FallReason.NO_APEX, message="touchdown again before the apex")
    ascent = Phase(
        "ascent",
        PhaseName.FLIGHT,
        flows.flight_flow,
        (Exit(apex, EventKind.APEX), again, *falls("flight", trunk, hip)),
        FallReason.NO_APEX,
    )
    return HybridSystem((descent, stance, ascent, compression), flows)

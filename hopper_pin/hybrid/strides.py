"""The hybrid system of a body with several feet: contact modes generated from the feet, walked
from a section to the next crossing of it (one stride, or half of one with a symmetry).

A mode is the set of feet on the ground. In a mode ``S`` the guards are, per foot (generated,
never written by hand):

* a foot ``f`` not in ``S`` touches down when its sphere's centre comes down to its radius above
  the ground, once it is *ready*: above :data:`ARM_HEIGHT` (a foot that has just lifted off, or
  a held massless leg placed at the ground, must first rise: the SLIP models' swing legs are
  placed, not swung through the ground); with ``touchdown="ahead"`` also ahead of the stance
  feet (its guard until then is its passing them: the rigid-leg walkers' swing foot scuffs the
  ground near mid-stance, which their models ignore); with ``touchdown="alternate"`` not the one
  of those feet that touched down last (Geyer's bipeds take turns);
* a foot ``f`` in ``S`` lifts off when its normal force comes down through 0;
* the section, where it lies in this mode; the falls: the base or a hip reaching the ground, a
  leg collapsing below :data:`LEG_COLLAPSE` of its rest length.

A touchdown is an inelastic impact of the stance feet with the feet touching down; the feet
within :data:`TOUCH_TOLERANCE` of the ground and moving down touch down with it (one impact).
Under ``contact="unilateral"`` a stance foot whose impulse would pull is released and the impact
solved again without it: it leaves the ground (the walkers' support transfer); under
``"bilateral"`` it stays. After a liftoff every stance foot whose normal force is not positive
lifts off too. Massless legs that leave the ground are put at their hold (``dynamics/contacts.py``).
Times in s, lengths in m, energies in J.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.integrate import solve_ivp

from hopper_pin.dynamics.contact_derivatives import ContactDerivatives
from hopper_pin.dynamics.contacts import ContactDynamics, RedundantContacts
from hopper_pin.errors import InputError
from hopper_pin.hybrid.body_events import BodyEvent, BodyFall, ModeEnd, Stride
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.model.body import Body, X, Z
from hopper_pin.settings import CONTACT_MODELS

LEG_COLLAPSE = 0.2
"""A leg counts as collapsed below this fraction of its rest length (hip to foot centre)."""
TOUCH_TOLERANCE = 1e-8
"""m: a foot this close above the ground and moving down touches down with the one that hit."""
ARM_HEIGHT = 1e-6
"""m: a swing foot no higher than this above the ground must rise above it before it can touch down."""
PULL_TOLERANCE = 1e-6
"""N: a stance foot's normal force below minus this at a stride's start is a pulling ground (a
massless leg that has just landed starts at 0)."""
MAX_PHASE_TIME = 5.0
"""s a mode may last before the stride ends in the fall ``timeout``."""
MAX_PHASE_EVALUATIONS = 100_000
"""Right-hand side evaluations one mode may take before the stride ends in ``work_limit``."""
MAX_EVENTS = 64
"""Events one stride may take before it ends in the fall ``too_many_events`` (chattering)."""


class NoDerivative(ValueError):
    """The stride map has no derivative here (what it says), or its variational equations failed."""


class _WorkLimit(Exception):
    """Internal: a mode took more than MAX_PHASE_EVALUATIONS right-hand sides."""


class _Fell(Exception):
    def __init__(self, fall: BodyFall) -> None:
        self.fall = fall


class Guard:
    """One event surface of a mode, in solve_ivp's protocol, with what it means (``kind``,
    ``foot``, a fall's ``message``) and, for the compiled engine, what it measures:
    ``spec = (measure, index, offset)``, the value being ``measure(index) - offset`` (``lead`` is
    the one measure whose value is its negative: ``offset - lead(index)``), crossed in
    ``direction`` (``engine/compiled_strides.py``; a test holds the two to agree)."""

    def __init__(self, value, direction: float, kind: str, foot: str | None = None, message: str = "",
                 spec: tuple[str, int, float] = ("", -1, 0.0)) -> None:  # fmt: skip
        self.value, self.direction, self.terminal = value, direction, True
        self.kind, self.foot, self.message, self.spec = kind, foot, message, spec

    def __call__(self, t: float, y: np.ndarray) -> float:
        return self.value(y)


class StrideWalk:
    """The Python engine of a body's strides: each mode integrated by solve_ivp (DOP853, ``rtol``,
    ``atol``) to its first event, located on the dense output."""

    def __init__(self, body: Body, section: Section, *, symmetry: Symmetry | None = None,
                 contact: str = "unilateral", rtol: float = 1e-10, atol: float = 1e-12,
                 max_phase_time: float = MAX_PHASE_TIME, record: bool = False) -> None:  # fmt: skip
        if contact not in CONTACT_MODELS:
            raise InputError(f"--contact: expected one of {', '.join(CONTACT_MODELS)}, got {contact!r}")
        self.body, self.dyn = body, ContactDynamics(body)
        self.section, self.symmetry, self.contact = section, symmetry, contact
        self.rtol, self.atol, self.max_phase_time, self.record = rtol, atol, max_phase_time, record
        self.n = body.nq
        self._key: tuple[bytes, frozenset] | None = None
        self._sol: tuple[np.ndarray, np.ndarray] | None = None
        self._pkey: bytes | None = None
        self._points: tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]] | None = None
        self.hips = {f.name: (f.chain[0] if f.chain else None) for f in body.feet}
        self.rest_legs = self._rest_legs()

    # ---------------------------------------------------------------- cached kinematics

    def solve(self, y: np.ndarray, mode: frozenset[str]) -> tuple[np.ndarray, np.ndarray]:
        key = (y.tobytes(), mode)
        if key != self._key:
            self._sol = self.dyn.solve(y, mode)
            self._key = key
        return self._sol  # type: ignore[return-value]

    def points(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """Foot centres, contact points (F, 2) and the hips' origins by coordinate (m)."""
        key = y.tobytes()
        if key != self._pkey:
            centres, contacts = self.dyn.points(y[: self.n])
            hips = {i: self.dyn.joint_origin(y[: self.n], i) for i in self.hips.values() if i is not None}
            self._points, self._pkey = (centres, contacts, hips), key
        return self._points  # type: ignore[return-value]

    def _rest_legs(self) -> dict[str, float]:
        y = self.dyn.hold(np.concatenate((self.body.rest_configuration, np.zeros(self.n))), frozenset())
        centres, _, hips = self.points(y)
        out = {}
        for k, f in enumerate(self.body.feet):
            hip = self.hips[f.name]
            out[f.name] = float(np.hypot(*(centres[k] - hips[hip]))) if hip is not None else 0.0
        return out

    # ---------------------------------------------------------------- the guards of a mode

    def height(self, y: np.ndarray, k: int) -> float:
        """Foot ``k``'s touchdown guard value (m): its centre's height above its radius."""
        return float(self.points(y)[0][k, 1] - self.body.feet[k].radius)

    def lead(self, y: np.ndarray, k: int, mode: frozenset[str]) -> float:
        """How far the stance feet's foremost contact point is ahead of foot ``k``'s (m)."""
        contacts = self.points(y)[1]
        stance = [j for j, f in enumerate(self.body.feet) if f.name in mode]
        return float(max(contacts[j, 0] for j in stance) - contacts[k, 0])

    def behind(self, k: int, mode: frozenset[str], y: np.ndarray) -> bool:
        """Whether foot ``k`` must be ahead of the stance feet and is not (by more than
        :data:`TOUCH_TOLERANCE`)."""
        return (
            self.body.feet[k].touchdown == "ahead" and bool(mode) and self.lead(y, k, mode) > TOUCH_TOLERANCE
        )

    def is_ready(self, y: np.ndarray, k: int, mode: frozenset[str], arm: float = ARM_HEIGHT) -> bool:
        """Whether swing foot ``k`` may touch down from ``y``: higher than ``arm`` (m) and, where it
        must be, ahead of the stance feet."""
        return self.height(y, k) > arm and not self.behind(k, mode, y)

    def guards(self, mode: frozenset[str], armed: bool, target: str | None, last: str | None,
               ready: set[str], y: np.ndarray) -> list[Guard]:  # fmt: skip
        """The guards of ``mode`` from ``y``: the section's where ``armed``; ``last`` is the
        alternating foot that touched down last; a swing foot not in ``ready`` gets the guard of
        what it waits for (passing the stance feet, or rising above :data:`ARM_HEIGHT`)."""
        body, n = self.body, self.n
        out: list[Guard] = []
        stance = [k for k, f in enumerate(body.feet) if f.name in mode]
        for k, f in enumerate(body.feet):
            if f.name in mode:
                row = 2 * stance.index(k) + 1
                out.append(Guard(lambda y, r=row: self.solve(y, mode)[1][r], -1.0, "liftoff", f.name,
                                 spec=("normal_force", stance.index(k), 0.0)))  # fmt: skip
                continue
            if f.touchdown == "alternate" and f.name == last:
                continue
            if f.name in ready:
                out.append(
                    Guard(
                        lambda y, k=k: self.height(y, k), -1.0, "touchdown", f.name, spec=("height", k, 0.0)
                    )
                )
            elif self.behind(k, mode, y):
                out.append(
                    Guard(lambda y, k=k: -self.lead(y, k, mode), 1.0, "ready", f.name, spec=("lead", k, 0.0))
                )
            else:
                out.append(Guard(lambda y, k=k: self.height(y, k) - ARM_HEIGHT, 1.0, "ready", f.name,
                                 spec=("height", k, ARM_HEIGHT)))  # fmt: skip
        if armed and self.section.kind == "apex" and not mode:
            out.append(Guard(lambda y: y[n + Z], -1.0, "section", spec=("apex", -1, 0.0)))
        if armed and self.section.kind == "midstance" and target in mode:
            k = body.foot_names.index(target)
            out.append(Guard(lambda y, k=k: y[X] - self.points(y)[1][k, 0], 1.0, "section", target,
                             spec=("midstance", k, 0.0)))  # fmt: skip
        out.append(Guard(lambda y: y[Z], -1.0, "fall", message="base_on_ground", spec=("base", -1, 0.0)))
        if body.n_base == 3:
            for f in body.feet:
                hip = self.hips[f.name]
                if hip is not None:
                    out.append(Guard(lambda y, h=hip: self.points(y)[2][h][1], -1.0, "fall", message="hip_on_ground",
                                     spec=("hip", hip, 0.0)))  # fmt: skip
        for k in stance:
            f = body.feet[k]
            hip, rest = self.hips[f.name], self.rest_legs[f.name]
            if hip is not None and rest > 0:

                def leg(y, k=k, h=hip, rest=rest):
                    centres, _, hips = self.points(y)
                    return float(np.hypot(*(centres[k] - hips[h]))) - LEG_COLLAPSE * rest

                out.append(Guard(leg, -1.0, "fall", f.name, "leg_collapsed", ("leg", k, LEG_COLLAPSE * rest)))
        return out

    # ---------------------------------------------------------------- one stride

    def target(self) -> str | None:
        """The foot whose touchdown or midstance ends the walk (the relabeled one with a symmetry)."""
        if self.section.foot is None:
            return None
        return self.symmetry.foot(self.section.foot) if self.symmetry else self.section.foot

    def first_last(self) -> str | None:
        """The alternating foot that counts as having touched down last at the section: the
        section's foot, or on the apex the last alternating foot in the file (the first lands)."""
        alternate = [f.name for f in self.body.feet if f.touchdown == "alternate"]
        if not alternate:
            return None
        if self.section.foot in alternate:
            return self.section.foot
        return alternate[-1]

    def run(self, y0: np.ndarray, mode0: frozenset[str], t0: float = 0.0) -> Stride:
        """One stride from the full state ``y0`` in ``mode0`` at ``t0`` to the section."""
        body = self.body
        y, mode, t = np.array(y0, dtype=float), frozenset(mode0), float(t0)
        last, target = self.first_last(), self.target()
        ready = {f.name for k, f in enumerate(body.feet) if f.name not in mode and self.is_ready(y, k, mode)}
        events: list[BodyEvent] = []
        pieces: list[tuple[frozenset[str], object]] = []
        touched: set[str] = set()
        self.nfev = 0
        try:
            self._check_start(y, mode, t)
            for _ in range(MAX_EVENTS):
                guards = self.guards(mode, self._armed(touched, target), target, last, ready, y)
                t, g, y_minus = self.integrate(mode, y, t, guards, pieces)
                if g.kind == "ready":
                    if self.is_ready(y_minus, body.foot_names.index(g.foot), mode, ARM_HEIGHT / 2):
                        ready.add(g.foot)
                    y = y_minus
                    continue
                if g.kind == "section":
                    e = self.dyn.energy(y_minus)
                    feet = (g.foot,) if g.foot else ()
                    events.append(BodyEvent(self.section.kind, t, feet, y_minus, y_minus, e, e, mode))
                    y = y_minus
                    break
                if g.kind == "touchdown":
                    event = self._touchdown(y_minus, mode, g.foot, t)
                    touched.update(event.feet)
                    last = next((f for f in event.feet if body.foot(f).touchdown == "alternate"), last)
                else:
                    event = self._liftoff(y_minus, mode, g.foot, t)
                events.append(event)
                self._ready_after(event, g.kind, last, ready)
                y, mode = event.after, event.mode
                if g.kind == "touchdown" and self.section.kind == "touchdown" and target in event.feet:
                    break
            else:
                raise _Fell(
                    BodyFall("too_many_events", t, mode, f"more than {MAX_EVENTS} events in one stride", y)
                )
        except _Fell as fell:
            f = fell.fall
            return Stride(tuple(events), float(t0), np.array(y0), frozenset(mode0), f.t, f.state, f.mode, f,
                          self.nfev, tuple(pieces))  # fmt: skip
        return Stride(tuple(events), float(t0), np.array(y0), frozenset(mode0), t, y, mode, None, self.nfev,
                      tuple(pieces))  # fmt: skip

    def _check_start(self, y: np.ndarray, mode: frozenset[str], t: float) -> None:
        if not np.all(np.isfinite(y)):
            raise _Fell(BodyFall("not_finite", t, mode, "start state is not finite", y))
        if self.contact == "unilateral" and mode:
            lam = self.solve(y, mode)[1]
            pulling = [f for k, f in enumerate(self.dyn.ordered(mode)) if lam[2 * k + 1] < -PULL_TOLERANCE]
            if pulling:
                message = f"the stance foot {', '.join(pulling)} pulls the ground at the start"
                raise _Fell(BodyFall("ground_pulls", t, mode, message, y))
        if self.section.kind == "apex" and any(self.height(y, k) <= 0.0 for k in range(len(self.body.feet))):
            raise _Fell(
                BodyFall("foot_below_ground", t, mode, "a foot at or below the ground at the apex", y)
            )

    def integrate(self, mode: frozenset[str], y: np.ndarray, t: float, guards: list[Guard],
                  pieces: list) -> tuple[float, Guard, np.ndarray]:  # fmt: skip
        """``mode`` integrated from ``(t, y)`` to its first event that is not a fall: its time, its
        guard and the state there (before any reset); _Fell otherwise."""
        end = self.solve_mode(mode, y, t, guards)
        self.nfev += end.nfev
        if self.record and end.piece is not None:
            pieces.append((mode, end.piece))
        if end.status == "redundant":
            raise _Fell(BodyFall("redundant_contacts", t, mode, end.message, y))
        if end.status == "work_limit":
            message = f"more than {MAX_PHASE_EVALUATIONS} right-hand side evaluations in one mode"
            raise _Fell(BodyFall("work_limit", t, mode, message, y))
        if end.status == "failed":
            raise _Fell(BodyFall("integration_failed", t, mode, end.message, y))
        if end.status == "timeout":
            what = ", ".join(sorted(mode)) or "flight"
            message = f"no event within {self.max_phase_time} s in {what}"
            raise _Fell(BodyFall("timeout", end.t, mode, message, end.y))
        g, y_minus = guards[end.guard], end.y
        if not np.all(np.isfinite(y_minus)):
            raise _Fell(BodyFall("not_finite", end.t, mode, "state is not finite", y_minus))
        if g.kind == "fall":
            raise _Fell(BodyFall(g.message, end.t, mode, g.message.replace("_", " "), y_minus))
        return end.t, g, y_minus

    @cached_property
    def derivatives(self) -> ContactDerivatives:
        """The exact derivatives of the body's modes, resets and guards."""
        return ContactDerivatives(self.dyn)

    def piece_sensitivity(
        self, mode: frozenset[str], piece, Y: np.ndarray, rtol: float, atol: float
    ) -> np.ndarray:
        """``Y = dy/dy0`` (2n, m) carried along a recorded piece of ``mode`` (``Stride.pieces``):
        ``dY/dt = (df/dy)(y(t)) Y`` with ``y(t)`` the piece's dense output, by solve_ivp (DOP853)."""
        t0, t1 = float(piece.t[0]), float(piece.t[-1])
        if not t1 > t0:
            return Y
        shape, der = Y.shape, self.derivatives

        def rhs(t: float, z: np.ndarray) -> np.ndarray:
            return (der.flow_jacobian(piece.sol(t), mode) @ z.reshape(shape)).ravel()

        sol = solve_ivp(rhs, (t0, t1), Y.ravel(), method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise NoDerivative(
                f"the variational equations of {', '.join(sorted(mode)) or 'flight'} failed: {sol.message}"
            )
        return sol.y[:, -1].reshape(shape)

    def solve_mode(self, mode: frozenset[str], y: np.ndarray, t: float, guards: list[Guard]) -> ModeEnd:
        """The Python engine's integration of ``mode`` from ``(t, y)`` to its first guard: solve_ivp
        (DOP853, terminal events, dense output where recording)."""
        n, calls = self.n, 0

        def flow(t: float, y: np.ndarray) -> np.ndarray:
            nonlocal calls
            calls += 1
            if calls > MAX_PHASE_EVALUATIONS:
                raise _WorkLimit
            return np.concatenate((y[n:], self.solve(y, mode)[0]))

        try:
            sol = solve_ivp(flow, (t, t + self.max_phase_time), y, method="DOP853", rtol=self.rtol, atol=self.atol,
                            events=guards, dense_output=self.record)  # fmt: skip
        except RedundantContacts as exc:
            return ModeEnd("redundant", t, y, message=str(exc))
        except _WorkLimit:
            return ModeEnd("work_limit", t, y, nfev=calls)
        piece = sol if self.record else None
        if sol.status == -1:
            return ModeEnd("failed", t, y, nfev=sol.nfev, piece=piece, message=sol.message)
        hits = [(float(te[0]), i) for i, te in enumerate(sol.t_events) if len(te)]
        if not hits:
            return ModeEnd("timeout", float(sol.t[-1]), sol.y[:, -1], nfev=sol.nfev, piece=piece)
        t_hit, i = min(hits)
        return ModeEnd("hit", t_hit, sol.y_events[i][0].copy(), i, sol.nfev, piece)

    def _ready_after(self, event: BodyEvent, kind: str, last: str | None, ready: set[str]) -> None:
        """The swing feet that may touch down after ``event`` (in place): a foot that lifted off, or
        an alternating foot whose turn it now is, only where it is above :data:`ARM_HEIGHT`."""
        for k, f in enumerate(self.body.feet):
            if f.name in event.mode:
                ready.discard(f.name)
                continue
            eligible = f.touchdown == "alternate" and kind == "touchdown" and f.name != last
            if f.name in event.feet or f.name in event.released or eligible:
                (ready.add if self.is_ready(event.after, k, event.mode) else ready.discard)(f.name)

    def _armed(self, touched: set[str], target: str | None) -> bool:
        """Whether the section's guard counts yet: the apex once every foot has touched down (with
        a symmetry: one); the midstance once the target foot has touched down in this stride."""
        if self.section.kind == "apex":
            return bool(touched) if self.symmetry else touched >= set(self.body.foot_names)
        return target in touched

    def _touchdown(self, y: np.ndarray, mode: frozenset[str], foot: str, t: float) -> BodyEvent:
        body = self.body
        down = {foot}
        for k, f in enumerate(body.feet):
            if (
                f.name not in mode
                and f.name != foot
                and f.touchdown != "alternate"
                and self.height(y, k) <= TOUCH_TOLERANCE
            ):
                if self._normal_velocity(y, f.name) < 0:
                    down.add(f.name)
        contacts = set(mode) | down
        released: list[str] = []
        while True:
            try:
                y_plus, impulse = self.dyn.impact(y, tuple(contacts))
            except RedundantContacts as exc:
                raise _Fell(BodyFall("redundant_contacts", t, mode, str(exc), y)) from None
            order = self.dyn.ordered(frozenset(contacts))
            pulled = [f for k, f in enumerate(order) if f in mode and impulse[2 * k + 1] < 0]
            if self.contact == "bilateral" or not pulled:
                break
            weakest = min(pulled, key=lambda f: impulse[2 * order.index(f) + 1])
            contacts.discard(weakest)
            released.append(weakest)
        if self.contact == "unilateral":
            landing = [f for k, f in enumerate(order) if f in down and impulse[2 * k + 1] < 0]
            if landing:
                message = f"the impact of {', '.join(landing)} would pull the ground"
                raise _Fell(BodyFall("touchdown_pulls", t, mode, message, y))
        new_mode = frozenset(contacts)
        y_plus = self.dyn.hold(y_plus, new_mode)
        if self.contact == "unilateral":  # a stance foot the impact leaves pulling leaves the ground
            lift = self._pulling(y_plus, new_mode, set(), frozenset(mode))
            if lift:
                released += sorted(lift)
                new_mode = frozenset(new_mode - lift)
                y_plus = self.dyn.hold(y_plus, new_mode)
        impulses = {f: (float(impulse[2 * k]), float(impulse[2 * k + 1])) for k, f in enumerate(order)}
        return BodyEvent("touchdown", t, self.dyn.ordered(frozenset(down)), y, y_plus, self.dyn.energy(y),
                         self.dyn.energy(y_plus), new_mode, tuple(released), impulses, foot, order)  # fmt: skip

    def _pulling(self, y: np.ndarray, mode: frozenset[str], up: set[str], among: frozenset[str]) -> set[str]:
        """``up`` and the feet of ``among`` that would pull the ground once ``up`` has left ``mode``
        (normal force not positive), in a cascade."""
        up = set(up)
        while True:
            rest = frozenset(mode - up)
            if not rest:
                return up
            lam = self.solve(y, rest)[1]
            more = [f for k, f in enumerate(self.dyn.ordered(rest)) if f in among and lam[2 * k + 1] <= 0.0]
            if not more:
                return up
            up.update(more)

    def _liftoff(self, y: np.ndarray, mode: frozenset[str], foot: str, t: float) -> BodyEvent:
        up = self._pulling(y, mode, {foot}, mode)
        new_mode = frozenset(mode - up)
        y_plus = self.dyn.hold(y, new_mode)
        return BodyEvent("liftoff", t, self.dyn.ordered(frozenset(up)), y, y_plus, self.dyn.energy(y),
                         self.dyn.energy(y_plus), new_mode, trigger=foot)  # fmt: skip

    def _normal_velocity(self, y: np.ndarray, foot: str) -> float:
        _, _, J, _ = self.dyn.terms(y[: self.n], y[self.n :], (foot,))
        return float(J[1] @ y[self.n :])

"""The compiled engine of a body's strides: each contact mode integrated by the core
(``_core/body.cpp``), the walk from mode to mode :class:`~hopper_pin.hybrid.strides.StrideWalk`'s.

The mode's guards cross to C++ as their ``Guard.spec`` (what they measure, on which foot, the
offset) and direction; the flow is the Python path's KKT system of the mode, with the held
coordinates' hold as a matrix (``ContactDerivatives.rate_hold``). The core's DOP853 and event
location follow solve_ivp step for step, so the engines agree to round-off
(``tests/test_body_engines.py``); a recorded piece comes back with scipy's own dense-output
objects around the core's coefficients. At the events the walk's contact forces, impacts and
energies are the core's too (:class:`CoreContacts`: the same KKT systems, in C++).
"""

from __future__ import annotations

import numpy as np

from hopper_pin.dynamics.contacts import DEPENDENT, ContactDynamics, RedundantContacts
from hopper_pin.engine.compiled import backend_name, core_module
from hopper_pin.engine.dense import dense_piece
from hopper_pin.errors import InputError
from hopper_pin.hybrid.body_events import ModeEnd
from hopper_pin.hybrid.sections import Section
from hopper_pin.hybrid.strides import MAX_PHASE_EVALUATIONS, Guard, NoDerivative, StrideWalk
from hopper_pin.hybrid.table_walk import TOO_SMALL_STEP
from hopper_pin.model.body import Body

STATUS = {
    "hit": "hit",
    "timeout": "timeout",
    "failed": "failed",
    "work_limit": "work_limit",
    "singular": "redundant",
}
"""The core's ends by the names of ``ModeEnd.status``."""


class CoreContacts(ContactDynamics):
    """:class:`~hopper_pin.dynamics.contacts.ContactDynamics` whose KKT solve, impact and energy
    (the same systems) run on the body core ``core``; ``mask`` gives a mode's code there."""

    def __init__(self, body: Body, core, mask) -> None:
        super().__init__(body)
        self.core, self.mask = core, mask

    def solve(self, y: np.ndarray, mode: frozenset[str]) -> tuple[np.ndarray, np.ndarray]:
        try:
            qdd, lam = self.core.forces(self.mask(mode), np.asarray(y, dtype=float))
        except RuntimeError:
            raise RedundantContacts.of(self.ordered(mode)) from None
        return np.asarray(qdd), np.asarray(lam)

    def impact(self, y: np.ndarray, feet) -> tuple[np.ndarray, np.ndarray]:
        mode = frozenset(feet)
        try:
            ok, y_plus, impulse = self.core.impact(self.mask(mode), np.asarray(y, dtype=float), DEPENDENT)
        except RuntimeError:
            raise RedundantContacts.of(self.ordered(mode)) from None
        if not ok:
            raise RedundantContacts.of(self.ordered(mode), rank=True)
        return np.asarray(y_plus), np.asarray(impulse)

    def energy(self, y: np.ndarray) -> float:
        return float(self.core.energy(np.asarray(y, dtype=float)))


class CompiledStrideWalk(StrideWalk):
    """:class:`StrideWalk` with each mode integrated by the compiled core."""

    def __init__(self, body: Body, section: Section, **options) -> None:
        super().__init__(body, section, **options)
        core = core_module()
        laws = dict(core.LAW_CODES)
        hips = [-1 if self.hips[f.name] is None else self.hips[f.name] for f in body.feet]
        springs = body.springs
        self.core = core.BodyCore(
            body.model.saveToString(), [f.centre_frame for f in body.feet], [f.contact_frame for f in body.feet],
            [float(f.radius) for f in body.feet], hips, [s.index for s in springs], [laws[s.law.name] for s in springs],
            [float(s.stiffness) for s in springs], [float(s.rest) for s in springs],
        )  # fmt: skip
        self.codes = dict(core.BODY_GUARD_CODES)
        self.ends = {code: name for name, code in core.BODY_END_CODES.items()}
        self.masks: dict[frozenset[str], int] = {}
        self.dyn = CoreContacts(body, self.core, self.mask)

    def mask(self, mode: frozenset[str]) -> int:
        """The core's code of ``mode`` (a bit per foot in the body's order), handed over once."""
        if mode not in self.masks:
            feet = [k for k, f in enumerate(self.body.feet) if f.name in mode]
            mask = sum(1 << k for k in feet)
            self.core.set_mode(
                mask, feet, [int(i) for i in self.dyn.free(mode)], self.derivatives.rate_hold(mode)
            )
            self.masks[mode] = mask
        return self.masks[mode]

    def height(self, y: np.ndarray, k: int) -> float:
        """Foot ``k``'s touchdown guard value (m), by the core's guard of that code."""
        return float(self.core.guard(self.codes["height"], k, 0.0, 1.0, self.mask(frozenset()), y))

    def spec(self, g: Guard) -> tuple[int, int, float, float]:
        """``g`` as the core takes it: ``sign * (measure - offset)`` crossed going down."""
        measure, index, offset = g.spec
        sign = g.direction if measure == "lead" else -g.direction
        return self.codes[measure], index, offset, sign

    def solve_mode(self, mode: frozenset[str], y: np.ndarray, t: float, guards: list[Guard]) -> ModeEnd:
        out = self.core.integrate(self.mask(mode), t, y, [self.spec(g) for g in guards], self.max_phase_time,
                                  self.rtol, self.atol, MAX_PHASE_EVALUATIONS, self.record)  # fmt: skip
        end, guard, t_end, y_end, calls, ts, t_old, t_new, y_old, F = out
        status = STATUS[self.ends[end]]
        piece = dense_piece(ts, t_old, t_new, y_old, F) if self.record and len(t_new) else None
        message = {
            "failed": TOO_SMALL_STEP,
            "redundant": f"the contacts of {', '.join(self.dyn.ordered(mode)) or 'flight'} are dependent",
        }.get(status, "")
        return ModeEnd(status, float(t_end), np.array(y_end), int(guard), int(calls), piece, message)

    def piece_sensitivity(
        self, mode: frozenset[str], piece, Y: np.ndarray, rtol: float, atol: float
    ) -> np.ndarray:
        """``Y`` carried along the core's recorded piece by the core (its flow Jacobian, ``body.cpp``)."""
        t0, t1 = float(piece.t[0]), float(piece.t[-1])
        if not t1 > t0:
            return Y
        try:
            return np.asarray(
                self.core.sensitivity(
                    self.mask(mode), *piece.steps, t0, t1, Y, rtol, atol, MAX_PHASE_EVALUATIONS
                )
            )
        except RuntimeError as exc:
            raise NoDerivative(
                f"the variational equations of {', '.join(sorted(mode)) or 'flight'} failed: {exc}"
            ) from None

    def guard_value(self, g: Guard, mode: frozenset[str], y: np.ndarray) -> float:
        """The core's value of ``g`` at ``y`` in ``mode``, in the Python guard's sign (for tests)."""
        code, index, offset, sign = self.spec(g)
        return -g.direction * self.core.guard(code, index, offset, sign, self.mask(mode), y)


def stride_walk(backend: str | None = None) -> type[StrideWalk]:
    """The stride walk of the backend ``name`` (``engine.backend_name``: ``None`` and ``"auto"``
    are compiled where the core imports); InputError for ``"generated"``, which is the hoppers'."""
    name = backend_name(backend)
    if name == "generated":
        raise InputError("backend generated: the generated tier takes one-footed hoppers only; a body runs on "
                         "--backend compiled or python")  # fmt: skip
    return CompiledStrideWalk if name == "compiled" else StrideWalk

"""The dynamics of a body with several feet in a contact mode (the set of feet on the ground).

``M(q) qdd + h(q, v) = tau(q) + J_S(q)^T lambda_S`` with ``J_S`` the stacked x-z Jacobians of
the contact points of the feet in the mode ``S`` (two rows per foot, in the body's foot order)
and ``lambda_S`` their ground forces (N; the second row of each pair is the normal force, > 0
pushing). The coordinates held in the mode (``Body.held``: massless legs in the air) drop out of
the KKT systems: their mass-matrix columns vanish and no stance contact moves with them. They
follow their hold: at rest (rate and acceleration 0), or, for an attack joint, the rate and
acceleration that keep the leg's world angle (``w . v = 0``, ``w . qdd = 0``).

* stance and flight: ``[[M_CC, J_C^T], [J_C, 0]] [qdd_C; -lambda] = [(tau - h)_C; -gamma]``;
* impact of the feet ``T`` (``e = 0``): ``[[M_CC, J_C^T], [J_C, 0]] [v+_C; -Lambda] = [(M v-)_C; 0]``.

Gravity is Pinocchio's (turned by the slope, ``model/body.py``). Lengths in m, forces in N,
impulses in N s, energies in J.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from hopper_pin.dynamics.terms import kkt_matrix
from hopper_pin.model.body import Body

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


DEPENDENT = 1e-9
"""Contacts whose Jacobian's smallest singular value is below this fraction of its largest are
dependent (an impact through them would take arbitrarily large impulses)."""


class RedundantContacts(np.linalg.LinAlgError):
    """The KKT system of a contact set is singular: its feet's constraints are dependent."""

    @classmethod
    def of(cls, feet: Sequence[str], rank: bool = False) -> RedundantContacts:
        """The error for ``feet`` (none: the flight), ``rank`` where their Jacobian's rank is short."""
        why = " (their Jacobian's rank is short)" if rank else ""
        return cls(f"the contacts of {', '.join(feet) or 'flight'} are dependent{why}")


class ContactDynamics:
    """Pinocchio terms of one :class:`~hopper_pin.model.body.Body` by contact mode."""

    def __init__(self, body: Body) -> None:
        self.body = body
        self.model, self.data = body.model, body.model.createData()
        self.n = body.model.nv
        self.index = {f.name: k for k, f in enumerate(body.feet)}
        self._zero = np.zeros(self.n)
        self._free: dict[frozenset[str], np.ndarray] = {}
        self._lower = np.tril_indices(self.n, -1)

    def free(self, mode: frozenset[str]) -> np.ndarray:
        """The coordinates not held in ``mode`` (in order)."""
        if mode not in self._free:
            held = set(self.body.held(mode))
            self._free[mode] = np.array([i for i in range(self.n) if i not in held], dtype=int)
        return self._free[mode]

    def spring_forces(self, q: np.ndarray) -> np.ndarray:
        tau = np.zeros(self.n)
        for s in self.body.springs:
            tau[s.index] = s.force(q[s.index])
        return tau

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        M = pin.crba(self.model, self.data, q).copy()
        M[self._lower] = M.T[self._lower]
        return M

    def terms(self, q: np.ndarray, v: np.ndarray, feet: Sequence[str]) -> tuple[np.ndarray, ...]:
        """``(M, h, J, gamma)`` with ``J`` (2k, n) and ``gamma = Jdot v`` (2k,) of ``feet``."""
        m, d = self.model, self.data
        M = self.mass_matrix(q)
        h = pin.nonLinearEffects(m, d, q, v).copy()
        pin.forwardKinematics(m, d, q, v, self._zero)
        pin.computeJointJacobians(m, d)
        J = np.zeros((2 * len(feet), self.n))
        gamma = np.zeros(2 * len(feet))
        for k, name in enumerate(feet):
            frame = self.body.feet[self.index[name]].contact_frame
            J[2 * k : 2 * k + 2] = pin.getFrameJacobian(m, d, frame, _LWA)[0:3:2]
            gamma[2 * k : 2 * k + 2] = pin.getFrameClassicalAcceleration(m, d, frame, _LWA).linear[0:3:2]
        return M, h, J, gamma

    def hold_rates(self, out: np.ndarray, mode: frozenset[str]) -> np.ndarray:
        """``out`` (rates or accelerations, n) with the held coordinates of ``mode`` set by their
        hold: 0 at a spring's rest, ``-(w . out) / w_j`` for an attack joint (in place)."""
        for j in self.body.held(mode):
            w = self.body.angle_rows.get(j)
            if w is None:
                out[j] = 0.0
            else:
                out[j] = 0.0
                out[j] = -(w @ out) / w[j]
        return out

    def solve(self, y: np.ndarray, mode: frozenset[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(qdd (n,), lambda (2k,))`` in ``mode`` at ``y``; RedundantContacts where singular."""
        n = self.n
        q, v = y[:n], y[n:]
        feet = self.ordered(mode)
        M, h, J, gamma = self.terms(q, v, feet)
        C = self.free(mode)
        rhs = np.concatenate(((self.spring_forces(q) - h)[C], -gamma))
        K = kkt_matrix(M[np.ix_(C, C)], J[:, C])
        try:
            sol = np.linalg.solve(K, rhs)
        except np.linalg.LinAlgError:
            raise RedundantContacts.of(feet) from None
        qdd = np.zeros(n)
        qdd[C] = sol[: len(C)]
        return self.hold_rates(qdd, mode), -sol[len(C) :]

    def impact(self, y: np.ndarray, feet: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(y+, Lambda (2k,))``: the inelastic impact that pins ``feet`` (N s per foot, x and z)."""
        n = self.n
        q, v = y[:n], y[n:]
        mode = frozenset(feet)
        order = self.ordered(mode)
        M, _, J, _ = self.terms(q, v, order)
        C = self.free(mode)
        s = np.linalg.svd(J[:, C], compute_uv=False)
        if len(s) and not s[-1] > DEPENDENT * s[0]:
            raise RedundantContacts.of(order, rank=True)
        K = kkt_matrix(M[np.ix_(C, C)], J[:, C])
        rhs = np.concatenate(((M @ v)[C], np.zeros(J.shape[0])))
        try:
            sol = np.linalg.solve(K, rhs)
        except np.linalg.LinAlgError:
            raise RedundantContacts.of(order) from None
        v_plus = v.copy()
        v_plus[C] = sol[: len(C)]
        return np.concatenate((q, self.hold_rates(v_plus, mode))), -sol[len(C) :]

    def ordered(self, mode: frozenset[str]) -> tuple[str, ...]:
        """The feet of ``mode`` in the body's order."""
        return tuple(f.name for f in self.body.feet if f.name in mode)

    def points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Foot-centre and contact-point positions (F, 2) in x and z (the ground's frame), m."""
        pin.framesForwardKinematics(self.model, self.data, q)
        centres = np.array([self.data.oMf[f.centre_frame].translation[0:3:2] for f in self.body.feet])
        contacts = np.array([self.data.oMf[f.contact_frame].translation[0:3:2] for f in self.body.feet])
        return centres, contacts

    def joint_origin(self, q: np.ndarray, coordinate: int) -> np.ndarray:
        """The origin (x, z) of the joint of ``coordinate`` after a kinematics pass at ``q``."""
        return self.data.oMi[coordinate + 1].translation[0:3:2].copy()

    def energy(self, y: np.ndarray) -> float:
        """Kinetic, gravity (Pinocchio's, with the slope) and spring energy at ``y`` (J)."""
        n = self.n
        q, v = y[:n], y[n:]
        e = pin.computeKineticEnergy(self.model, self.data, q, v) + pin.computePotentialEnergy(
            self.model, self.data, q
        )
        return float(e + sum(s.energy(q[s.index]) for s in self.body.springs))

    def hold(self, y: np.ndarray, mode: frozenset[str]) -> np.ndarray:
        """A copy of ``y`` with the held coordinates of ``mode`` at their hold: a spring's rest with
        rate 0, or the attack joint's angle with the rate that keeps it."""
        n, body = self.n, self.body
        out = np.array(y, dtype=float)
        held = body.held(mode)
        for j in held:
            if j in body.rest:
                out[j] = body.rest[j]
        for f in body.feet:
            j = f.attack_joint
            if j is not None and j in held:
                out[j] += (f.attack - self.leg_angle(out[:n], f.name)) / body.angle_rows[j][j]
        self.hold_rates(out[n:], mode)
        return out

    def leg_angle(self, q: np.ndarray, foot: str) -> float:
        """The angle (rad) from the downward vertical of the line from the foot's attack joint to
        its centre, positive with the foot ahead (on a slope: its angle from the ground's normal
        less the slope)."""
        f = self.body.feet[self.index[foot]]
        pin.framesForwardKinematics(self.model, self.data, q)
        d = self.data.oMf[f.centre_frame].translation - self.data.oMi[f.attack_joint + 1].translation
        return float(np.arctan2(d[0], -d[2])) - self.body.slope

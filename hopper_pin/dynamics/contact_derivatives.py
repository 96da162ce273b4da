"""Exact first derivatives of a body's contact modes, impacts, holds and guards (Pinocchio).

The body of ``dynamics/contacts.py`` in a contact mode ``S`` with free coordinates ``C``: the
KKT systems are differentiated as the hopper's (``derivatives.py``), with the rows of every
stance foot and the held coordinates out of them. Pinocchio's analytical RNEA derivatives give
``d(M a + h)/d(q, v)``; each contact point's second and third kinematic derivatives follow from
its Jacobian and the joint axes on its path (:func:`~hopper_pin.dynamics.derivatives.point_hessian`;
a branch of the tree is its own serial chain). The held coordinates' rates and accelerations
are linear in the others (``ContactDynamics.hold_rates``, a constant row per attack joint): the
matrix :meth:`ContactDerivatives.rate_hold` of that map carries them.

* mode ``S``: ``[[M_CC, J_C^T], [J_C, 0]] [d qdd_C; -d lambda] = [-(dRNEA/dq - d(J^T lambda)/dq -
  dtau/dq)_C dq - (dRNEA/dv)_C dv; -(d(J a + gamma)/dq dq + d gamma/dv dv)]``;
* impact of the feet ``F``: ``[[M_CC, J_C^T], [J_C, 0]] [d v+_C; -d Lambda] = [d(M (v- - v+))/dq dq
  + d(J^T Lambda)/dq dq + M_C: dv-; -d(J v+)/dq dq]``;
* hold: a held spring coordinate's row is 0; an attack joint's ``q_j + (attack - angle(q)) / w_j``
  has the row ``e_j - grad angle / w_j``.

States are ``y = [q, v]`` (2n,); Jacobians (2n, 2n). ``tests/test_body_monodromy.py`` checks
every piece against central differences.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from hopper_pin.dynamics.contacts import ContactDynamics
from hopper_pin.dynamics.derivatives import point_hessian, point_third
from hopper_pin.dynamics.terms import kkt_matrix
from hopper_pin.model.body import X, Z

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.ReferenceFrame.WORLD
_XZ = [0, 2]


class ContactDerivatives:
    """Exact Jacobians of one body's flows, impacts, holds and guards by contact mode."""

    def __init__(self, dyn: ContactDynamics) -> None:
        self.dyn, self.body = dyn, dyn.body
        self.model, self.data = dyn.model, dyn.model.createData()
        self.n = n = dyn.n
        r = np.arange(n)
        self._lo, self._hi = np.minimum.outer(r, r), np.maximum.outer(r, r)
        self._holds: dict[frozenset[str], np.ndarray] = {}

    # ------------------------------------------------------------ building blocks

    def rate_hold(self, mode: frozenset[str]) -> np.ndarray:
        """The matrix (n, n) of ``ContactDynamics.hold_rates`` in ``mode`` (a linear map)."""
        if mode not in self._holds:
            self._holds[mode] = np.column_stack([self.dyn.hold_rates(e, mode) for e in np.eye(self.n)])
        return self._holds[mode]

    def _rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        return np.array(dq), np.array(dv)

    def _spring_jacobian(self, q: np.ndarray) -> np.ndarray:
        out = np.zeros((self.n, self.n))
        for s in self.body.springs:
            out[s.index, s.index] = s.dforce(q[s.index])
        return out

    def _jacobians(self, q: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def _contact(self, foot: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """After :meth:`_jacobians`: the x-z rows of ``foot``'s contact-point Jacobian (2, n),
        its Hessian ``T`` (n, n, 2) and third derivative ``U`` (n, n, n, 2)."""
        m, d = self.model, self.data
        frame = self.body.feet[self.dyn.index[foot]].contact_frame
        jlin = pin.getFrameJacobian(m, d, frame, _LWA)[:3].copy()
        axes = pin.getFrameJacobian(m, d, frame, _WORLD)[3:].copy()
        T = point_hessian(jlin, axes, self._lo, self._hi)
        U = point_third(jlin, axes, T, self._lo, self._hi)
        return jlin[_XZ], T[..., _XZ], U[..., _XZ]

    # ------------------------------------------------------------ flows

    def mode_terms(self, y: np.ndarray, mode: frozenset[str]) -> tuple[np.ndarray, ...]:
        """``(qdd (n,), lambda (2k,), d qdd/dy (n, 2n), d lambda/dy (2k, 2n))`` in ``mode``."""
        n, dyn = self.n, self.dyn
        q, v = y[:n], y[n:]
        qdd, lam = dyn.solve(y, mode)
        feet, C = dyn.ordered(mode), dyn.free(mode)
        M = dyn.mass_matrix(q)
        dq, dv = self._rnea(q, v, qdd)
        self._jacobians(q)
        J = np.zeros((2 * len(feet), n))
        g_lam = np.zeros((n, n))
        bottom = np.zeros((2 * len(feet), 2 * n))
        for k, foot in enumerate(feet):
            J[2 * k : 2 * k + 2], T, U = self._contact(foot)
            g_lam += np.einsum("ijc,c->ij", T, lam[2 * k : 2 * k + 2])
            bottom[2 * k : 2 * k + 2, :n] = -(
                np.einsum("ijc,i->cj", T, qdd) + np.einsum("ijkc,i,j->ck", U, v, v)
            )
            bottom[2 * k : 2 * k + 2, n:] = -2.0 * np.einsum("ijc,j->ci", T, v)
        top = np.hstack((-(dq - g_lam - self._spring_jacobian(q)), -dv))[C]
        sol = np.linalg.solve(kkt_matrix(M[np.ix_(C, C)], J[:, C]), np.vstack((top, bottom)))
        raw = np.zeros((n, 2 * n))
        raw[C] = sol[: len(C)]
        return qdd, lam, self.rate_hold(mode) @ raw, -sol[len(C) :]

    def flow(self, y: np.ndarray, mode: frozenset[str]) -> np.ndarray:
        """The flow ``[v; qdd]`` of ``mode`` at ``y`` (2n,)."""
        return np.concatenate((y[self.n :], self.dyn.solve(y, mode)[0]))

    def flow_jacobian(self, y: np.ndarray, mode: frozenset[str]) -> np.ndarray:
        """``d f / dy`` of the flow ``[v; qdd]`` of ``mode`` (2n, 2n)."""
        n = self.n
        out = np.zeros((2 * n, 2 * n))
        out[:n, n:] = np.eye(n)
        out[n:] = self.mode_terms(y, mode)[2]
        return out

    # ------------------------------------------------------------ resets

    def impact_jacobian(self, y: np.ndarray, feet: Sequence[str]) -> np.ndarray:
        """``d y+ / d y-`` of ``ContactDynamics.impact`` pinning ``feet`` (2n, 2n)."""
        n, dyn = self.n, self.dyn
        q, v = y[:n], y[n:]
        mode = frozenset(feet)
        order, C = dyn.ordered(mode), dyn.free(mode)
        y_plus, Lam = dyn.impact(y, order)
        v_plus = y_plus[n:]
        M = dyn.mass_matrix(q)
        zero = np.zeros(n)
        top_q = self._rnea(q, zero, v - v_plus)[0] - self._rnea(q, zero, zero)[0]
        self._jacobians(q)
        J = np.zeros((2 * len(order), n))
        bottom = np.zeros((2 * len(order), 2 * n))
        for k, foot in enumerate(order):
            J[2 * k : 2 * k + 2], T, _ = self._contact(foot)
            top_q += np.einsum("ijc,c->ij", T, Lam[2 * k : 2 * k + 2])
            bottom[2 * k : 2 * k + 2, :n] = -np.einsum("ijc,i->cj", T, v_plus)
        top = np.hstack((top_q, M))[C]
        sol = np.linalg.solve(kkt_matrix(M[np.ix_(C, C)], J[:, C]), np.vstack((top, bottom)))
        raw = np.zeros((n, 2 * n))
        raw[:, n:] = np.eye(n)
        raw[C] = sol[: len(C)]
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n] = np.eye(n)
        out[n:] = self.rate_hold(mode) @ raw
        return out

    def hold_jacobian(self, y: np.ndarray, mode: frozenset[str]) -> np.ndarray:
        """``d hold(y) / d y`` of ``ContactDynamics.hold`` in ``mode`` (2n, 2n)."""
        n, body = self.n, self.body
        held = body.held(mode)
        q = np.array(y[:n], dtype=float)
        D = np.eye(n)
        for j in held:
            if j in body.rest:
                q[j], D[j] = body.rest[j], 0.0
        for f in body.feet:
            j = f.attack_joint
            if j is not None and j in held:
                w = body.angle_rows[j][j]
                D[j] = D[j] - (self.angle_gradient(q, f.name) @ D) / w
                q[j] += (f.attack - self.dyn.leg_angle(q, f.name)) / w
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n] = D
        out[n:, n:] = self.rate_hold(mode)
        return out

    def angle_gradient(self, q: np.ndarray, foot: str) -> np.ndarray:
        """``d angle / dq`` (n,) of ``ContactDynamics.leg_angle``."""
        f = self.body.feet[self.dyn.index[foot]]
        m, d = self.model, self.data
        self._jacobians(q)
        jid = f.attack_joint + 1
        delta = (d.oMf[f.centre_frame].translation - d.oMi[jid].translation)[_XZ]
        ddelta = (pin.getFrameJacobian(m, d, f.centre_frame, _LWA) - pin.getJointJacobian(m, d, jid, _LWA))[
            _XZ
        ]
        return (-delta[1] * ddelta[0] + delta[0] * ddelta[1]) / (delta @ delta)

    def energy_gradient(self, y: np.ndarray) -> np.ndarray:
        """Gradient (2n,) of ``ContactDynamics.energy``: ``(1/2) v^T (dM/dq) v`` (from the RNEA
        derivative of ``M(q) v``), gravity's generalized force less the springs', and ``M v``."""
        n = self.n
        q, v = y[:n], y[n:]
        zero = np.zeros(n)
        dMv = self._rnea(q, zero, v)[0] - self._rnea(q, zero, zero)[0]
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q)
        return np.concatenate(
            (0.5 * v @ dMv + gravity - self.dyn.spring_forces(q), self.dyn.mass_matrix(q) @ v)
        )

    # ------------------------------------------------------------ guards

    def height_gradient(self, y: np.ndarray, foot: str) -> np.ndarray:
        """Gradient (2n,) of the touchdown guard: the foot centre's height above its radius."""
        self._jacobians(y[: self.n])
        frame = self.body.feet[self.dyn.index[foot]].centre_frame
        out = np.zeros(2 * self.n)
        out[: self.n] = pin.getFrameJacobian(self.model, self.data, frame, _LWA)[2]
        return out

    def midstance_gradient(self, y: np.ndarray, foot: str) -> np.ndarray:
        """Gradient (2n,) of the midstance guard ``x - x_contact`` of ``foot``."""
        self._jacobians(y[: self.n])
        frame = self.body.feet[self.dyn.index[foot]].contact_frame
        out = np.zeros(2 * self.n)
        out[: self.n] = -pin.getFrameJacobian(self.model, self.data, frame, _LWA)[0]
        out[X] += 1.0
        return out

    def normal_force_gradient(self, y: np.ndarray, mode: frozenset[str], foot: str) -> np.ndarray:
        """Gradient (2n,) of the liftoff guard: ``foot``'s normal force in ``mode``."""
        row = 2 * self.dyn.ordered(mode).index(foot) + 1
        return self.mode_terms(y, mode)[3][row]

    def apex_gradient(self) -> np.ndarray:
        """Gradient (2n,) of the apex guard ``zdot``."""
        out = np.zeros(2 * self.n)
        out[self.n + Z] = 1.0
        return out

"""Exact first derivatives of the phase dynamics, the resets and the guards (Pinocchio).

Everything is built from Pinocchio's analytical RNEA derivatives (``computeRNEADerivatives``)
and its joint Jacobians, plus the kinematic second and third derivatives of the contact point,
which follow in closed form on a serial chain: with ``J_i`` the contact point's linear Jacobian
column and ``w_i`` the world axis of joint ``i`` (zero for a prismatic joint),

    d2 p / dq_i dq_j = w_m x J_M,   m = min(i, j), M = max(i, j)     (chain order),

and ``d(w_m)/dq_k = w_k x w_m`` for ``k < m``. Pinocchio's own constrained-dynamics derivatives
assume a regular mass matrix; here the KKT systems are differentiated directly:

* flight: ``M_ff qdd_f = (tau - h)_f`` gives ``d qdd_f = -M_ff^-1 (dRNEA - dtau)_f``;
* stance: ``[[M, J^T], [J, 0]] [d qdd; -d lambda] = [-(dRNEA/dq - d(J^T lambda)/dq - dtau/dq) dq -
  dRNEA/dv dv; -(d(J a + gamma)/dq dq + d gamma/dv dv)]``;
* impact: ``[[M, J^T], [J, 0]] [d v+; -d Lambda] = [d(M (v- - v+))/dq dq + d(J^T Lambda)/dq dq +
  M dv-; -d(J v+)/dq dq]``.

States are ``y = [q, v]`` (2n,); Jacobians are (2n, 2n). Only for :class:`PinocchioDynamics`;
``tests/test_derivatives.py`` checks every piece against central differences.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hopper_pin.dynamics.terms import (
    PinocchioDynamics,
    impact,
    kkt_matrix,
    spring_forces,
    stance_accelerations,
)
from hopper_pin.model.layout import Z

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_WORLD = pin.ReferenceFrame.WORLD


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis, broadcast (numpy.cross without its axis bookkeeping)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def point_hessian(jlin: np.ndarray, axes: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``T[i, j] = d2 p / dq_i dq_j = w_min(i,j) x J_max(i,j)`` (n, n, 3) of a point with linear
    Jacobian ``jlin`` (3, n) and joint axes ``axes`` (3, n; zero off the point's path from the
    root, as in its frame Jacobian, so a branch of a tree is its own serial chain); ``lo``, ``hi``
    are the index arrays ``min(i, j)``, ``max(i, j)`` (Pinocchio numbers a parent before its
    children)."""
    cross = _cross(axes.T[:, None, :], jlin.T[None, :, :])  # w_a x J_b
    return cross[lo, hi]


def point_third(
    jlin: np.ndarray, axes: np.ndarray, T: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """``U[i, j, k] = d3 p / dq_i dq_j dq_k`` (n, n, n, 3) from ``d T_ij / dq_k`` (``T`` of
    :func:`point_hessian`)."""
    n = len(lo)
    first = _cross(axes.T[:, None, None, :], T[None, :, :, :])[lo, hi]  # w_lo x T[hi, k]
    turn = _cross(axes.T[:, None, :], axes.T[None, :, :])  # w_k x w_a
    second = _cross(turn[:, :, None, :], jlin.T[None, None, :, :])[:, lo, hi]  # (k, i, j, 3)
    below = np.arange(n)[:, None, None] < lo[None, :, :]
    return first + np.where(below[..., None], second, 0.0).transpose(1, 2, 0, 3)


class Derivatives:
    """Exact Jacobians of one hopper's flows, resets and guards."""

    def __init__(self, dyn: PinocchioDynamics) -> None:
        if not isinstance(dyn, PinocchioDynamics):
            raise TypeError("exact derivatives need PinocchioDynamics")
        self.dyn = dyn
        hopper = dyn.hopper
        self.model = hopper.model
        self.data = hopper.model.createData()
        self.n = hopper.model.nv
        self.contact = hopper.foot.contact_frame
        self.foot = hopper.foot.centre_frame
        r = np.arange(self.n)
        self._lo, self._hi = np.minimum.outer(r, r), np.maximum.outer(r, r)
        self.free = np.array(hopper.layout.free)
        self.held = list(hopper.layout.held)

    # ------------------------------------------------------------ building blocks

    def _crba(self, q: np.ndarray) -> np.ndarray:
        return self.dyn.mass_matrix(q)

    def _spring_jacobian(self, q: np.ndarray) -> np.ndarray:
        """``d tau / dq`` (diagonal)."""
        out = np.zeros((self.n, self.n))
        for s in self.dyn.hopper.springs:
            out[s.index, s.index] = s.dforce(q[s.index])
        return out

    def _rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dq, dv, _ = pin.computeRNEADerivatives(self.model, self.data, q, v, a)
        return np.array(dq), np.array(dv)

    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Contact point linear Jacobian (3, n), joint axes (3, n) and the Hessian tensor
        ``T[i, j] = d2 p / dq_i dq_j`` (n, n, 3), all in the world frame."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        jlin = pin.getFrameJacobian(m, d, self.contact, _LWA)[:3].copy()
        axes = pin.getFrameJacobian(m, d, self.contact, _WORLD)[3:].copy()
        return jlin, axes, point_hessian(jlin, axes, self._lo, self._hi)

    # ------------------------------------------------------------ flows

    def flight_jacobian(self, y: np.ndarray) -> np.ndarray:
        """``d f / dy`` of the flight flow ``[v (held: 0); qdd]`` (2n, 2n). The held joints are
        locked at their rest in flight, so the flow does not depend on their coordinates: those
        columns are zero."""
        n, f = self.n, self.free
        q, v = y[:n].copy(), y[n:]
        q[self.held] = self.dyn.hopper.layout.rest
        qdd = self.dyn.flight_qdd(q, v, spring_forces(self.dyn, q))
        dq, dv = self._rnea(q, v, qdd)
        M = self._crba(q)
        rhs = np.hstack((dq - self._spring_jacobian(q), dv))[f]
        out = np.zeros((2 * n, 2 * n))
        out[f, n + f] = 1.0
        out[n + f] = -np.linalg.solve(M[np.ix_(f, f)], rhs)
        out[:, self.held] = 0.0
        return out

    def stance(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(qdd, lambda, d qdd/dy (n, 2n), d lambda/dy (2, 2n))`` in stance."""
        n = self.n
        q, v = y[:n], y[n:]
        M, h, J, gamma = self.dyn.stance_terms(q, v)
        M, J = M.copy(), J.copy()
        qdd, lam = stance_accelerations(M, h, spring_forces(self.dyn, q), J, gamma)
        dq, dv = self._rnea(q, v, qdd)
        jlin, axes, T = self._kinematics(q)
        rows = [0, 2]
        Txz = T[:, :, rows]  # (n, n, 2)
        g_lam = np.einsum("ijc,c->ij", Txz, lam)  # d(J^T lambda)_i / dq_j
        U = point_third(jlin, axes, T, self._lo, self._hi)[:, :, :, rows]
        c_q = np.einsum("ijc,i->cj", Txz, qdd) + np.einsum("ijkc,i,j->ck", U, v, v)
        c_v = 2.0 * np.einsum("ijc,j->ci", Txz, v)
        top = np.hstack((-(dq - g_lam - self._spring_jacobian(q)), -dv))
        bottom = np.hstack((-c_q, -c_v))
        sol = np.linalg.solve(kkt_matrix(M, J), np.vstack((top, bottom)))
        return qdd, lam, sol[:n], -sol[n:]

    def stance_jacobian(self, y: np.ndarray) -> np.ndarray:
        """``d f / dy`` of the stance flow ``[v; qdd]`` (2n, 2n)."""
        n = self.n
        out = np.zeros((2 * n, 2 * n))
        out[:n, n:] = np.eye(n)
        out[n:] = self.stance(y)[2]
        return out

    # ------------------------------------------------------------ resets and guards

    def impact_jacobian(self, y: np.ndarray) -> np.ndarray:
        """``d y+ / d y-`` of the touchdown impact (2n, 2n)."""
        n = self.n
        q, v = y[:n], y[n:]
        M, _, J, _ = self.dyn.stance_terms(q, v)
        M, J = M.copy(), J.copy()
        v_plus, Lam = impact(M, J, v)
        jlin, axes, T = self._kinematics(q)
        Txz = T[:, :, [0, 2]]
        zero = np.zeros(n)
        dq_w, _ = self._rnea(q, zero, v - v_plus)
        dq_g, _ = self._rnea(q, zero, zero)
        top_q = (dq_w - dq_g) + np.einsum("ijc,c->ij", Txz, Lam)
        bottom_q = -np.einsum("ijc,i->cj", Txz, v_plus)
        rhs = np.vstack((np.hstack((top_q, M)), np.hstack((bottom_q, np.zeros((2, n))))))
        sol = np.linalg.solve(kkt_matrix(M, J), rhs)
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n] = np.eye(n)
        out[n:] = sol[:n]
        return out

    def touchdown_gradient(self, y: np.ndarray) -> np.ndarray:
        """Gradient of the touchdown guard ``z_foot - r`` (2n,)."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, y[: self.n])
        pin.updateFramePlacements(m, d)
        out = np.zeros(2 * self.n)
        out[: self.n] = pin.getFrameJacobian(m, d, self.foot, _LWA)[2]
        return out

    def liftoff_gradient(self, y: np.ndarray) -> np.ndarray:
        """Gradient of the liftoff guard ``f_z`` (2n,)."""
        return self.stance(y)[3][1]

    def apex_gradient(self) -> np.ndarray:
        out = np.zeros(2 * self.n)
        out[self.n + Z] = 1.0
        return out


def saltation(
    reset_jacobian: np.ndarray, f_minus: np.ndarray, f_plus: np.ndarray, guard_gradient: np.ndarray
) -> np.ndarray:
    """The saltation matrix ``DR + (f+ - DR f-) grad g^T / (grad g^T f-)`` of a transition."""
    return reset_jacobian + np.outer(f_plus - reset_jacobian @ f_minus, guard_gradient) / (
        guard_gradient @ f_minus
    )

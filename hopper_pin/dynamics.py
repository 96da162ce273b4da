"""Phase dynamics: mass matrix, bias, foot contact kinematics, KKT stance system, impact, energy.

Conventions (DESIGN.md): ``M(q) qdd + h(q, v) = tau(q) + J(q)^T lambda`` where ``tau`` are the
spring forces, ``J`` (2 x 5) the Jacobian of the contact point in the x-z plane and ``lambda``
the ground reaction force on the foot (N, ``lambda[1] > 0`` pushes up). ``gamma = Jdot v``.

The foot is exactly massless, so ``M`` is singular along ``l``. Pinocchio's own constrained
solvers return NaN for that; the KKT systems here are solved directly and are regular:

* stance: ``[[M, J^T], [J, 0]] [qdd; -lambda] = [tau - h; -gamma]``;
* flight: the leg is held at ``l = l0`` (``ldot = 0``), so the ``l`` row and column drop out
  (Pinocchio: ABA on the model with the leg joint locked; by hand: ``M[:4, :4] qdd = (tau - h)[:4]``);
* touchdown impact (``e = 0``): ``[[M, J^T], [J, 0]] [v+; -Lambda] = [M v-; 0]``.

The contact point is the body-fixed point on the leg axis at ``l + r`` from the hip (``r`` the
foot radius; ``r = 0`` gives the point foot). Lengths in m, angles in rad, forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from .model import Hopper, HopperParameters
from .springs import Spring
from .state import NQ, PHI, L

_FREE = slice(0, L)  # the coordinates that move in flight (all but l)


class Dynamics(Protocol):
    """What the hybrid integrator needs from a model; :class:`PinocchioDynamics` is the main one."""

    params: HopperParameters
    hip: Spring
    leg: Spring

    def flight_qdd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations (5,) in flight, leg held at ``l0`` (``lddot = 0``), under forces ``tau``."""

    def stance_terms(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(M, h, J, gamma)``."""

    def contact_point(self, q: np.ndarray) -> np.ndarray:
        """Contact point (x, z), m."""

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        """Foot (sphere centre) position (x, z), m."""

    def hip_position(self, q: np.ndarray) -> np.ndarray:
        """Hip position (x, z), m."""

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """J."""

    def gravity_energy(self, q: np.ndarray) -> float:
        """J, zero at z = 0."""


class PinocchioDynamics:
    """Dynamics terms from Pinocchio for a loaded :class:`~hopper_pin.model.Hopper`."""

    def __init__(self, hopper: Hopper) -> None:
        self.hopper = hopper
        self.params = hopper.params
        self.hip = hopper.hip
        self.leg = hopper.leg
        self._model = hopper.model
        self._data = hopper.model.createData()
        self._contact = hopper.contact_frame
        self._foot = hopper.foot_frame
        self._zero = np.zeros(hopper.model.nv)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._lower = np.tril_indices(hopper.model.nv, -1)
        self._flight_model, self._flight_data = _locked_leg_model(hopper)
        probe = pin.crba(self._model, self._data, np.linspace(0.1, 0.5, hopper.model.nq))
        self._crba_full = bool(np.allclose(probe, probe.T))

    def _crba(self, q: np.ndarray) -> np.ndarray:
        """``M(q)``, Pinocchio's buffer (valid until the next call)."""
        m = pin.crba(self._model, self._data, q)
        if not self._crba_full:  # older Pinocchio fills the upper triangle only
            m[self._lower] = m.T[self._lower]
        return m

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self._crba(q).copy()

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.nonLinearEffects(self._model, self._data, q, v).copy()

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(self._model, self._data, q)
        return pin.getFrameJacobian(self._model, self._data, self._contact, self._lwa)[0:3:2].copy()

    def contact_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self._model, self._data, q, v, self._zero)
        acc = pin.getFrameClassicalAcceleration(self._model, self._data, self._contact, self._lwa)
        return acc.linear[0:3:2].copy()

    def flight_qdd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Pinocchio's ABA on the model with the leg joint locked at ``l0``."""
        if self._flight_model is None:
            return flight_accelerations(
                self._crba(q), pin.nonLinearEffects(self._model, self._data, q, v), tau
            )
        qdd = np.zeros(NQ)
        qdd[_FREE] = pin.aba(self._flight_model, self._flight_data, q[_FREE], v[_FREE], tau[_FREE])
        return qdd

    def stance_terms(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        m, d = self._model, self._data
        M = self._crba(q)
        h = pin.nonLinearEffects(m, d, q, v)
        pin.forwardKinematics(m, d, q, v, self._zero)  # one pass for both J and gamma
        pin.computeJointJacobians(m, d)
        J = pin.getFrameJacobian(m, d, self._contact, self._lwa)[0:3:2]
        gamma = pin.getFrameClassicalAcceleration(m, d, self._contact, self._lwa).linear[0:3:2]
        return M, h, J, gamma

    def _frame(self, q: np.ndarray, frame: int) -> np.ndarray:
        pin.forwardKinematics(self._model, self._data, q)
        return pin.updateFramePlacement(self._model, self._data, frame).translation[0:3:2].copy()

    def contact_point(self, q: np.ndarray) -> np.ndarray:
        return self._frame(q, self._contact)

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        return self._frame(q, self._foot)

    def hip_position(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self._model, self._data, q)
        return self._data.oMi[4].translation[0:3:2].copy()

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(pin.computeKineticEnergy(self._model, self._data, q, v))

    def gravity_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self._model, self._data, q))


def _locked_leg_model(hopper: Hopper) -> tuple[pin.Model | None, pin.Data | None]:
    """The model with the leg joint locked at ``l0`` for flight, or (None, None) when Pinocchio
    cannot reduce it (e.g. a link and a joint of the same name): flight then solves with ``M``."""
    locked = pin.neutral(hopper.model)
    locked[L] = hopper.params.leg_rest
    try:
        model = pin.buildReducedModel(hopper.model, [hopper.model.getJointId(hopper.joint_names[4])], locked)
    except (ValueError, RuntimeError):
        return None, None
    return model, model.createData()


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^-1 b`` by LAPACK's dgesv (a quarter of numpy.linalg.solve's overhead at this size)."""
    _, _, x, info = dgesv(a, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular system (dgesv info {info})")
    return x


def _kkt(M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The KKT matrix ``[[M, J^T], [J, 0]]`` shared by the stance and impact systems."""
    n, m = M.shape[0], J.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n] = M
    K[:n, n:] = J.T
    K[n:, :n] = J
    return K


def spring_forces(dyn: Dynamics, q: np.ndarray) -> np.ndarray:
    """Generalized spring forces (5,): hip torque on ``phi`` (Nm), leg force on ``l`` (N)."""
    tau = np.zeros(NQ)
    tau[PHI] = dyn.hip.force(q[PHI])
    tau[L] = dyn.leg.force(q[L])
    return tau


def stance_accelerations(
    M: np.ndarray, h: np.ndarray, tau: np.ndarray, J: np.ndarray, gamma: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the stance KKT system; returns ``(qdd (5,), lambda (2,))``."""
    sol = _solve(_kkt(M, J), np.concatenate((tau - h, -gamma)))
    return sol[: M.shape[0]], -sol[M.shape[0] :]


def stance_solution(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(qdd, lambda)`` of the stance phase at ``(q, v)``: accelerations and ground force (N)."""
    M, h, J, gamma = dyn.stance_terms(q, v)
    return stance_accelerations(M, h, spring_forces(dyn, q), J, gamma)


def flight_accelerations(M: np.ndarray, h: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Accelerations in flight from ``M`` and ``h``, the leg held at its rest length (``lddot = 0``)."""
    qdd = np.zeros(M.shape[0])
    qdd[_FREE] = _solve(M[_FREE, _FREE], (tau - h)[_FREE])
    return qdd


def impact(M: np.ndarray, J: np.ndarray, v_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inelastic (e = 0) impact: returns ``(v+ (5,), Lambda (2,))`` with ``M (v+ - v-) = J^T Lambda``."""
    sol = _solve(_kkt(M, J), np.concatenate((M @ v_minus, np.zeros(J.shape[0]))))
    return sol[: M.shape[0]], -sol[M.shape[0] :]


@dataclass(frozen=True)
class Energy:
    """Energy split (J): kinetic, gravity (zero at z = 0), hip spring, leg spring, and total."""

    kinetic: float
    gravity: float
    hip_spring: float
    leg_spring: float

    @property
    def total(self) -> float:
        return self.kinetic + self.gravity + self.hip_spring + self.leg_spring


def energy(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> Energy:
    """Total mechanical energy of state ``(q, v)`` split by source."""
    return Energy(
        dyn.kinetic_energy(q, v),
        dyn.gravity_energy(q),
        dyn.hip.energy(q[PHI]),
        dyn.leg.energy(q[L]),
    )

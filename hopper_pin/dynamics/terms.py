"""Phase dynamics: mass matrix, bias, contact kinematics, KKT stance system, impact, energy.

Conventions: ``M(q) qdd + h(q, v) = tau(q) + J(q)^T lambda`` where ``tau`` are the spring
forces, ``J`` (2 x n) the Jacobian of the contact point in the x-z plane and ``lambda`` the
ground reaction force on the foot (N, ``lambda[1] > 0`` pushes up). ``gamma = Jdot v``.

Held joints (a zero column of ``M``, the paper's massless leg) make ``M`` singular. Pinocchio's
own constrained solvers return NaN for that; the KKT systems here are solved directly and are
regular (the loader checks):

* stance: ``[[M, J^T], [J, 0]] [qdd; -lambda] = [tau - h; -gamma]``;
* flight: held joints stay at rest (``qdd = 0`` there), so their rows and columns drop out
  (Pinocchio: ABA on the model with the held joints locked; else ``M_ff qdd_f = (tau - h)_f``);
* touchdown impact (``e = 0``): ``[[M, J^T], [J, 0]] [v+; -Lambda] = [M v-; 0]``.

The contact point is the foot's body-fixed point ``radius`` from the sphere's centre along the
foot axis (for the paper: on the leg axis at ``l + r`` from the hip). Lengths in m, angles in rad,
forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dgesv

from hopper_pin.model.hopper import Hopper
from hopper_pin.model.layout import StateLayout

if TYPE_CHECKING:
    from hopper_pin.hybrid.engine import Engine


class Dynamics(Protocol):
    """What the hybrid integrator needs from a model; :class:`PinocchioDynamics` is the main one."""

    hopper: Hopper
    layout: StateLayout
    engine: Engine | None
    """What runs the hybrid system in place of the Python path; None: the Python path."""

    def flight_qdd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Accelerations (n,) in flight, held joints at rest (zero there), under forces ``tau``."""

    def stance_terms(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(M, h, J, gamma)``."""

    def contact_point(self, q: np.ndarray) -> np.ndarray:
        """Contact point (x, z), m."""

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        """Foot (sphere centre) position (x, z), m."""

    def hip_position(self, q: np.ndarray) -> np.ndarray:
        """Hip (first joint below the trunk) position (x, z), m."""

    def hip_and_foot(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip and foot-centre positions (x, z), m."""

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """J."""

    def gravity_energy(self, q: np.ndarray) -> float:
        """J, zero at z = 0."""


class PinocchioDynamics:
    """Dynamics terms from Pinocchio for a loaded :class:`~hopper_pin.model.hopper.Hopper`."""

    engine: Engine | None = None
    """What runs the hybrid system of this model in place of the Python path
    (:class:`hopper_pin.hybrid.Engine`); None: the Python path."""

    def __init__(self, hopper: Hopper) -> None:
        self.hopper = hopper
        self.layout = hopper.layout
        self._model = hopper.model
        self._data = hopper.model.createData()
        self._contact = hopper.foot.contact_frame
        self._foot = hopper.foot.centre_frame
        self._hip = hopper.hip_joint
        self._zero = np.zeros(hopper.model.nv)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self._lower = np.tril_indices(hopper.model.nv, -1)
        free = hopper.layout.free
        self._free = slice(0, len(free)) if free == tuple(range(len(free))) else np.array(free)
        self.flight_model, self._flight_data = _locked_model(hopper)
        """The model with the held joints locked (what flies; None where no joint is held)."""
        self._held, self._rest = list(hopper.layout.held), np.array(hopper.layout.rest)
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
        if self.flight_model is None:
            if self._held:  # locked at rest, as in the reduced model
                q = q.copy()
                q[self._held] = self._rest
            return flight_accelerations(
                self._crba(q), pin.nonLinearEffects(self._model, self._data, q, v), tau, self._free
            )
        qdd = np.zeros(self._model.nv)
        f = self._free
        qdd[f] = pin.aba(self.flight_model, self._flight_data, q[f], v[f], tau[f])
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
        return self._data.oMi[self._hip].translation[0:3:2].copy()

    def hip_and_foot(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip and foot-centre positions (x, z) from one kinematics pass, m."""
        pin.forwardKinematics(self._model, self._data, q)
        foot = pin.updateFramePlacement(self._model, self._data, self._foot).translation[0:3:2]
        return self._data.oMi[self._hip].translation[0:3:2].copy(), foot.copy()

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return float(pin.computeKineticEnergy(self._model, self._data, q, v))

    def gravity_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self._model, self._data, q))


def _locked_model(hopper: Hopper) -> tuple[pin.Model | None, pin.Data | None]:
    """The model with the held joints locked at rest for flight, or (None, None) when there are
    none or Pinocchio cannot reduce it (e.g. a link and a joint of the same name): flight then
    solves with ``M``."""
    layout = hopper.layout
    if not layout.held:
        return None, None
    locked = pin.neutral(hopper.model)
    locked[list(layout.held)] = layout.rest
    try:
        model = pin.buildReducedModel(hopper.model, [i + 1 for i in layout.held], locked)
    except (ValueError, RuntimeError):
        return None, None
    return model, model.createData()


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a^-1 b`` by LAPACK's dgesv (a quarter of numpy.linalg.solve's overhead at this size)."""
    _, _, x, info = dgesv(a, b)
    if info != 0:
        raise np.linalg.LinAlgError(f"singular system (dgesv info {info})")
    return x


def kkt_matrix(M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The KKT matrix ``[[M, J^T], [J, 0]]`` shared by the stance and impact systems."""
    n, m = M.shape[0], J.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n] = M
    K[:n, n:] = J.T
    K[n:, :n] = J
    return K


def spring_forces(dyn: Dynamics, q: np.ndarray) -> np.ndarray:
    """Generalized spring forces (n,): torques (Nm) on revolute, forces (N) on prismatic joints."""
    tau = np.zeros(len(q))
    for s in dyn.hopper.springs:
        tau[s.index] = s.force(q[s.index])
    return tau


def stance_accelerations(
    M: np.ndarray, h: np.ndarray, tau: np.ndarray, J: np.ndarray, gamma: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the stance KKT system; returns ``(qdd (5,), lambda (2,))``."""
    sol = _solve(kkt_matrix(M, J), np.concatenate((tau - h, -gamma)))
    return sol[: M.shape[0]], -sol[M.shape[0] :]


def stance_solution(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(qdd, lambda)`` of the stance phase at ``(q, v)``: accelerations and ground force (N)."""
    M, h, J, gamma = dyn.stance_terms(q, v)
    return stance_accelerations(M, h, spring_forces(dyn, q), J, gamma)


def flight_accelerations(M: np.ndarray, h: np.ndarray, tau: np.ndarray, free) -> np.ndarray:
    """Accelerations in flight from ``M`` and ``h`` on the ``free`` coordinates (held ones: 0)."""
    qdd = np.zeros(M.shape[0])
    f = (free, free) if isinstance(free, slice) else np.ix_(free, free)
    qdd[free] = _solve(M[f], (tau - h)[free])
    return qdd


def impact(M: np.ndarray, J: np.ndarray, v_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inelastic (e = 0) impact: returns ``(v+ (5,), Lambda (2,))`` with ``M (v+ - v-) = J^T Lambda``."""
    sol = _solve(kkt_matrix(M, J), np.concatenate((M @ v_minus, np.zeros(J.shape[0]))))
    return sol[: M.shape[0]], -sol[M.shape[0] :]


@dataclass(frozen=True)
class Energy:
    """Energy split (J): kinetic, gravity (zero at height 0), each spring by joint, and total."""

    kinetic: float
    gravity: float
    springs: tuple[tuple[str, float], ...]

    @property
    def total(self) -> float:
        total = self.kinetic + self.gravity
        for _, e in self.springs:
            total += e
        return total


def energy(dyn: Dynamics, q: np.ndarray, v: np.ndarray) -> Energy:
    """Total mechanical energy of state ``(q, v)`` split by source."""
    return Energy(
        dyn.kinetic_energy(q, v),
        dyn.gravity_energy(q),
        tuple((s.joint, s.energy(q[s.index])) for s in dyn.hopper.springs),
    )


def state_energy(dyn: Dynamics, y: np.ndarray) -> float:
    """Total mechanical energy (J) of the full state ``y = [q, v]``."""
    n = dyn.layout.nq
    return energy(dyn, y[:n], y[n:]).total

"""A second, hand-derived implementation of the hopper dynamics in plain numpy (DESIGN.md).

Used by the tests to check Pinocchio's terms and by ``scripts/bench.py`` for comparison. With a
massless leg of rotational inertia ``J_l`` the mass matrix is constant::

    M = [[m, 0, 0,        0,   0],
         [0, m, 0,        0,   0],
         [0, 0, J_b + J_l, J_l, 0],
         [0, 0, J_l,      J_l, 0],
         [0, 0, 0,        0,   0]],     h = [0, m g, 0, 0, 0],

and the contact point, at ``L = l + r`` from the hip along the leg, is
``c = (x + d sin(theta) + L sin(psi), z - d cos(theta) - L cos(psi))`` with ``psi = theta + phi``.
"""

from __future__ import annotations

import math

import numpy as np

from .dynamics import flight_accelerations
from .model import Hopper


class ClosedFormDynamics:
    """Hand-derived terms with the same interface as :class:`~hopper_pin.dynamics.PinocchioDynamics`."""

    def __init__(self, hopper: Hopper) -> None:
        p = hopper.params
        self.params = p
        self.hip = hopper.hip
        self.leg = hopper.leg
        m, jb, jl = p.trunk_mass, p.trunk_inertia, p.leg_inertia
        self._M = np.diag([m, m, jb + jl, jl, 0.0])
        self._M[2, 3] = self._M[3, 2] = jl
        self._h = np.array([0.0, m * p.gravity, 0.0, 0.0, 0.0])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return self._M.copy()

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self._h.copy()

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        d, big_l = self.params.d, q[4] + self.params.foot_radius
        th, psi = q[2], q[2] + q[3]
        s, c, st, ct = math.sin(psi), math.cos(psi), math.sin(th), math.cos(th)
        return np.array(
            [
                [1.0, 0.0, d * ct + big_l * c, big_l * c, s],
                [0.0, 1.0, d * st + big_l * s, big_l * s, -c],
            ]
        )

    def contact_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        d, big_l = self.params.d, q[4] + self.params.foot_radius
        th, psi = q[2], q[2] + q[3]
        thd, psid, ld = v[2], v[2] + v[3], v[4]
        s, c, st, ct = math.sin(psi), math.cos(psi), math.sin(th), math.cos(th)
        return np.array(
            [
                -d * st * thd**2 - big_l * s * psid**2 + 2.0 * ld * c * psid,
                d * ct * thd**2 + big_l * c * psid**2 + 2.0 * ld * s * psid,
            ]
        )

    def flight_qdd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return flight_accelerations(self._M, self._h, tau)

    def stance_terms(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self._M, self._h, self.contact_jacobian(q), self.contact_drift(q, v)

    def _along_leg(self, q: np.ndarray, length: float) -> np.ndarray:
        th, psi = q[2], q[2] + q[3]
        d = self.params.d
        return np.array(
            [
                q[0] + d * math.sin(th) + length * math.sin(psi),
                q[1] - d * math.cos(th) - length * math.cos(psi),
            ]
        )

    def contact_point(self, q: np.ndarray) -> np.ndarray:
        return self._along_leg(q, q[4] + self.params.foot_radius)

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        return self._along_leg(q, q[4])

    def hip_position(self, q: np.ndarray) -> np.ndarray:
        return self._along_leg(q, 0.0)

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return 0.5 * float(v @ self._M @ v)

    def gravity_energy(self, q: np.ndarray) -> float:
        return self.params.trunk_mass * self.params.gravity * float(q[1])

"""A second, hand-derived implementation of the paper's hopper in plain numpy.

Used by the tests to check Pinocchio's terms and by ``scripts/bench.py`` for comparison. The
chain is the paper's (``q = [x, z, theta, phi, l]``, hip ``d`` below the CoM), with an optional
point mass ``m_f`` and inertia ``i_f`` on the foot (the CHLS-with-a-foot example). With
``psi = theta + phi``, ``L = l + r`` and the foot centre
``f = (x + d sin(theta) + l sin(psi), z - d cos(theta) - l cos(psi))``::

    M = [[m, 0, 0,    0,   0],
         [0, m, 0,    0,   0],
         [0, 0, J_b + J, J, 0],
         [0, 0, J,    J,   0],
         [0, 0, 0,    0,   0]]  +  m_f J_f^T J_f,        J = J_l + i_f,
    h = [0, m g, 0, 0, 0]  +  m_f J_f^T (gamma_f + [0, g]),

``J_f`` and ``gamma_f = Jdot_f v`` being the foot centre's Jacobian and drift. The contact point,
``L`` from the hip along the leg, has the same expressions with ``l`` replaced by ``L``.
"""

from __future__ import annotations

import math

import numpy as np

from hopper_pin.dynamics.terms import flight_accelerations
from hopper_pin.model.hopper import Hopper


def _point(q: np.ndarray, d: float, length: float) -> np.ndarray:
    th, psi = q[2], q[2] + q[3]
    return np.array(
        [q[0] + d * math.sin(th) + length * math.sin(psi), q[1] - d * math.cos(th) - length * math.cos(psi)]
    )


def _jacobian(q: np.ndarray, d: float, length: float) -> np.ndarray:
    th, psi = q[2], q[2] + q[3]
    s, c, st, ct = math.sin(psi), math.cos(psi), math.sin(th), math.cos(th)
    return np.array(
        [[1.0, 0.0, d * ct + length * c, length * c, s], [0.0, 1.0, d * st + length * s, length * s, -c]]
    )


def _drift(q: np.ndarray, v: np.ndarray, d: float, length: float) -> np.ndarray:
    th, psi = q[2], q[2] + q[3]
    thd, psid, ld = v[2], v[2] + v[3], v[4]
    s, c, st, ct = math.sin(psi), math.cos(psi), math.sin(th), math.cos(th)
    return np.array(
        [
            -d * st * thd**2 - length * s * psid**2 + 2.0 * ld * c * psid,
            d * ct * thd**2 + length * c * psid**2 + 2.0 * ld * s * psid,
        ]
    )


class ClosedFormDynamics:
    """Hand-derived terms with the same interface as :class:`~hopper_pin.dynamics.terms.PinocchioDynamics`."""

    engine = None
    """It runs on the Python path only."""

    def __init__(self, hopper: Hopper) -> None:
        if hopper.layout.q_names != ("x", "z", "theta", "phi", "l"):
            raise ValueError("the closed form covers the paper's chain only (q = x, z, theta, phi, l)")
        v = hopper.value
        self.hopper = hopper
        self.layout = hopper.layout
        self._d, self._r, self._g = float(v("d")), float(v("foot.radius")), float(v("gravity"))
        foot = hopper.foot.link
        self._mf = float(v(f"{foot}.mass"))
        m, jb = float(v("trunk.mass")), float(v("trunk.inertia"))
        jl = float(v("leg.inertia")) + float(v(f"{foot}.inertia"))
        others = [
            k
            for k, p in hopper.registry.items()
            if p.field == "mass" and p.target not in (hopper.trunk_link, foot) and v(k) != 0
        ]
        if others:
            raise ValueError(f"the closed form has no term for {', '.join(others)}")
        self._m = m
        self._M0 = np.diag([m, m, jb + jl, jl, 0.0])
        self._M0[2, 3] = self._M0[3, 2] = jl
        self._h0 = np.array([0.0, m * self._g, 0.0, 0.0, 0.0])
        self._free = slice(0, 4) if hopper.layout.held == (4,) else slice(0, 5)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        if self._mf == 0.0:
            return self._M0.copy()
        Jf = _jacobian(q, self._d, q[4])
        return self._M0 + self._mf * Jf.T @ Jf

    def bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if self._mf == 0.0:
            return self._h0.copy()
        Jf = _jacobian(q, self._d, q[4])
        return self._h0 + self._mf * Jf.T @ (_drift(q, v, self._d, q[4]) + np.array([0.0, self._g]))

    def contact_jacobian(self, q: np.ndarray) -> np.ndarray:
        return _jacobian(q, self._d, q[4] + self._r)

    def contact_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return _drift(q, v, self._d, q[4] + self._r)

    def flight_qdd(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return flight_accelerations(self.mass_matrix(q), self.bias(q, v), tau, self._free)

    def stance_terms(
        self, q: np.ndarray, v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.mass_matrix(q), self.bias(q, v), self.contact_jacobian(q), self.contact_drift(q, v)

    def contact_point(self, q: np.ndarray) -> np.ndarray:
        return _point(q, self._d, q[4] + self._r)

    def foot_position(self, q: np.ndarray) -> np.ndarray:
        return _point(q, self._d, q[4])

    def hip_position(self, q: np.ndarray) -> np.ndarray:
        return _point(q, self._d, 0.0)

    def hip_and_foot(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.hip_position(q), self.foot_position(q)

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def gravity_energy(self, q: np.ndarray) -> float:
        return self._g * (self._m * float(q[1]) + self._mf * float(self.foot_position(q)[1]))

"""Resets: the maps applied to the full state ``y = [q, v]`` (2n,) at an event, with Jacobians.

* touchdown: the inelastic impact (``e = 0``), ``q+ = q-`` and ``v+`` from
  ``[[M, J^T], [J, 0]] [v+; -Lambda] = [M v-; 0]`` (``dynamics.impact``);
* liftoff: the held joints (the paper's massless leg) back to their rest position and zero rate;
* apex: none (the section is crossed without a jump).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hopper_pin.dynamics.terms import Dynamics, impact, kkt_matrix
from hopper_pin.model.layout import StateLayout

JACOBIAN_STEP = 1e-7
"""Central-difference step for the impact Jacobian's ``q`` columns, scaled by ``max(1, |q_j|)``."""


@dataclass(frozen=True)
class ImpactReset:
    """Touchdown: an inelastic impact at the contact point."""

    name = "impact"
    dyn: Dynamics

    def apply(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(y+, Lambda)``: the state after the impact and the contact impulse (N s, x and z)."""
        n = self.dyn.layout.nq
        q, v = y[:n], y[n:]
        M, _, J, _ = self.dyn.stance_terms(q, v)
        v_plus, impulse = impact(M, J, v)
        return np.concatenate((q, v_plus)), impulse

    def __call__(self, y: np.ndarray) -> np.ndarray:
        return self.apply(y)[0]

    def jacobian(self, y: np.ndarray) -> np.ndarray:
        """``dy+/dy-`` (2n, 2n): the ``v`` columns exactly (``(K^-1)_vv M``, the impact is linear
        in ``v-``), the ``q`` columns by central differences."""
        n = self.dyn.layout.nq
        y = np.asarray(y, dtype=float)
        q = y[:n]
        M, _, J, _ = self.dyn.stance_terms(q, y[n:])
        out = np.zeros((2 * n, 2 * n))
        out[:n, :n] = np.eye(n)
        out[n:, n:] = np.linalg.solve(kkt_matrix(M, J), np.vstack((M, np.zeros((J.shape[0], n)))))[:n]
        for j in range(n):
            h = JACOBIAN_STEP * max(1.0, abs(q[j]))
            up, down = y.copy(), y.copy()
            up[j] += h
            down[j] -= h
            out[n:, j] = (self(up)[n:] - self(down)[n:]) / (2.0 * h)
        return out


@dataclass(frozen=True)
class LiftoffReset:
    """Liftoff: the held joints jump to their rest position with zero rate (energy of the held
    spring is lost, ``-1/2 K (l0 - l)^2`` for the paper's leg)."""

    name = "held"
    layout: StateLayout
    _jacobian: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = self.layout.nq
        keep = np.ones(2 * n)
        keep[list(self.layout.held)] = 0.0
        keep[[n + i for i in self.layout.held]] = 0.0
        object.__setattr__(self, "_jacobian", np.diag(keep))

    def apply(self, y: np.ndarray) -> tuple[np.ndarray, None]:
        return self.layout.reset_held(y), None

    def __call__(self, y: np.ndarray) -> np.ndarray:
        return self.layout.reset_held(y)

    def jacobian(self, y: np.ndarray) -> np.ndarray:
        """``dy+/dy-`` (2n, 2n): the identity with the held joints' rows zeroed."""
        return self._jacobian.copy()

"""Guards: the event surfaces ``g(y) = 0`` that end a phase, with their values and gradients.

A guard is crossed when ``g`` passes 0 in its ``direction`` (solve_ivp's event protocol: the
guard is called as ``guard(t, y)`` and carries ``terminal`` and ``direction``). The gradient
``dg/dy`` (2n,) is exact where the guard is linear in the state and by central differences
otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

GRADIENT_STEP = 1e-7
"""Central-difference step for guard gradients, scaled by ``max(1, |y_j|)``."""


@dataclass(frozen=True)
class Guard:
    """An event surface ``value(y) = 0`` crossed in ``direction`` (-1: going down)."""

    name: str
    value: Callable[[np.ndarray], float]
    direction: float = -1.0
    exact_gradient: Callable[[np.ndarray], np.ndarray] | None = None
    terminal: bool = True
    rate: Callable[[np.ndarray], float] | None = None
    """``d value / dt`` along the flow, where the value can dip below 0 and come back between two
    of the solver's points (the leg's length near the bottom of the stance): its rise through 0,
    a local minimum of the value, is located on the dense output and the guard fires at its
    crossing before it where the value there is negative (``phase_solver.py``)."""

    def __call__(self, t: float, y: np.ndarray) -> float:
        return self.value(y)

    def gradient(self, y: np.ndarray) -> np.ndarray:
        """``dg/dy`` (2n,) at the full state ``y``."""
        y = np.asarray(y, dtype=float)
        if self.exact_gradient is not None:
            return self.exact_gradient(y)
        out = np.empty(len(y))
        for j in range(len(y)):
            h = GRADIENT_STEP * max(1.0, abs(y[j]))
            up, down = y.copy(), y.copy()
            up[j] += h
            down[j] -= h
            out[j] = (self.value(up) - self.value(down)) / (2.0 * h)
        return out


def coordinate_guard(name: str, index: int, size: int, direction: float = -1.0) -> Guard:
    """The guard ``y[index] = 0`` (e.g. the apex ``zdot = 0``), with its exact gradient."""
    grad = np.zeros(size)
    grad[index] = 1.0
    return Guard(name, lambda y: y[index], direction, lambda y: grad.copy())

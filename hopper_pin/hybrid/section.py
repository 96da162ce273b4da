"""The apex Poincare section: ``zdot = 0`` in flight, going down (docs/conventions.md).

``embed`` takes a section state (the coordinates of ``StateLayout.section_names``) to the full
state ``[q, v]`` at apex (``x = x0``, ``zdot = 0``, held joints at rest); ``project`` takes a full
state back. Both are affine, so their Jacobians are constant 0/1 matrices.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hopper_pin.hybrid.guards import Guard, coordinate_guard
from hopper_pin.model.layout import StateLayout


@dataclass(frozen=True)
class ApexSection:
    """The apex section of one state layout."""

    layout: StateLayout

    def embed(self, x: np.ndarray, x0: float = 0.0) -> np.ndarray:
        """Full state (2n,) at apex from the section state ``x``."""
        return self.layout.full(x, x0)

    def project(self, y: np.ndarray) -> np.ndarray:
        """Section state from the full state ``y`` (2n,)."""
        return self.layout.section(y)

    @cached_property
    def embed_jacobian(self) -> np.ndarray:
        """``d embed / dx`` (2n, section size)."""
        out = np.zeros((2 * self.layout.nq, self.layout.section_size))
        out[list(self.layout.section_index), range(self.layout.section_size)] = 1.0
        return out

    @cached_property
    def project_jacobian(self) -> np.ndarray:
        """``d project / dy`` (section size, 2n)."""
        return self.embed_jacobian.T.copy()

    @cached_property
    def guard(self) -> Guard:
        """``zdot = 0`` going down."""
        return coordinate_guard("apex", self.layout.zdot, 2 * self.layout.nq)

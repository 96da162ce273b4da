"""The apex Poincare map ``P``: reduced apex state -> next reduced apex state.

Section state in the order of ``dyn.layout.section_names`` (for the paper's models
``[z, theta, phi, xdot, thetadot, phidot]``). A fall is reported in the result (``apex is None``),
never raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import Dynamics
from .hybrid import DEFAULT_ATOL, DEFAULT_RTOL, Simulation, simulate


@dataclass(frozen=True)
class MapValue:
    """``P(x)``: the next apex section state, or None with the simulation that fell."""

    apex: np.ndarray | None
    simulation: Simulation


def return_map(
    dyn: Dynamics, apex: np.ndarray, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL
) -> MapValue:
    """Evaluate the apex return map once at integrator tolerances ``rtol``/``atol``."""
    sim = simulate(dyn, apex, 1, rtol=rtol, atol=atol)
    return MapValue(sim.apexes[-1] if sim.success else None, sim)

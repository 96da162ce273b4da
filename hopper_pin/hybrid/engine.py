"""The engine contract: what runs the hybrid system of one dynamics object in place of the
Python path (the table walk of ``simulation.py``, the variational equations of
``variational.py``, one return map a row for a batch).

A dynamics object names its engine in ``dyn.engine``: None for the Python path (as
:class:`~hopper_pin.dynamics.PinocchioDynamics` has it), an :class:`Engine` otherwise (the
compiled core's, ``hopper_pin.engine``). An engine may decline a call by returning None (a model
or a run it cannot take); the Python path runs it then. Both follow the same phase table, events,
resets and falls (``phases.py``), and one test suite holds them to the same physics
(``tests/test_engines.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from hopper_pin.hybrid.simulation import Controller, Simulation
    from hopper_pin.hybrid.variational import Perturbed, VariationalResult


class Engine(Protocol):
    """An engine of the hybrid system (times in s, tolerances solve_ivp's)."""

    def simulate(
        self,
        apex: np.ndarray,
        steps: int,
        controller: Controller | None = None,
        *,
        rtol: float,
        atol: float,
        max_phase_time: float,
        leg_min: float,
        x0: float,
        max_calls: int,
        record: bool,
    ) -> Simulation | None:
        """``steps`` steps from the apex section state ``apex`` (``hybrid.simulate``'s)."""

    def variational(
        self,
        apex: np.ndarray,
        rtol: float,
        atol: float,
        *,
        max_phase_time: float,
        leg_min: float,
        steps: int,
        parameters: Sequence[Perturbed],
    ) -> VariationalResult | None:
        """``DP`` (and ``dP/dp`` for ``parameters``) by the variational equations."""

    def apex_batch(
        self, X: np.ndarray, steps: int, rtol: float, atol: float, leg_min: float, threads: int
    ) -> np.ndarray | None:
        """The return map at every row of ``X`` (N, section size), a row of NaN where it falls."""

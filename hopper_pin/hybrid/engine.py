"""The engine contract: what runs the hybrid system of one dynamics object in place of the
Python path (the table walk of ``table_walk.py``, the variational equations of
``variational.py``, one return map a row for a batch).

A dynamics object names its engine in ``dyn.engine``: None for the Python path (as
:class:`~hopper_pin.dynamics.PinocchioDynamics` has it), an :class:`Engine` otherwise (the
compiled core's, ``hopper_pin.engine``). An engine may decline a call by returning None (a model
or a run it cannot take); the Python path runs it then. Both walk the same phase table, events,
resets and falls (``phases.py``), and one test suite holds them to the same physics
(``tests/test_engines.py``).

A run with a controller goes through one loop (``simulation.py``) over a :class:`Stepper`: the
phases walked part by part, from a phase to an event where the controller acts, on the model of
the parameters in force.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from hopper_pin.hybrid.events import Event, EventKind, Fall

if TYPE_CHECKING:
    from hopper_pin.hybrid.recording import Trajectory
    from hopper_pin.hybrid.simulation import Simulation
    from hopper_pin.hybrid.variational import Perturbed, VariationalResult


@dataclass(frozen=True)
class Part:
    """What a :class:`Stepper` ran: the events in order (their states and energies), the time
    (s) and full state where it ended (after the last event's reset), the least hip to
    foot-centre distance over its stance (m; inf without stance), its fall if it fell, the
    right-hand side evaluations it took, and whether it ended at the section (the step done)."""

    events: tuple[Event, ...]
    t: float
    y: np.ndarray
    min_leg_length: float
    fall: Fall | None
    nfev: int
    step_done: bool


class Stepper(Protocol):
    """The phase table of one model walked part by part (times in s, states ``[q, v]``)."""

    def run(self, start: str | None, t: float, y: np.ndarray, stop: EventKind | None) -> Part:
        """From the phase ``start`` (None: the step's first, with the checks at the apex) at
        ``(t, y)`` to the section, or just after the event ``stop``, or a fall."""

    def energy(self, y: np.ndarray) -> float:
        """The total energy at ``y`` (J)."""

    def reset_held(self, y: np.ndarray) -> np.ndarray:
        """``y`` with the held joints at their rest and at rest."""

    def with_inputs(self, values: Mapping[str, float]) -> Stepper:
        """The stepper of the base model with the registry parameters ``values``."""

    def normal_force(self, y: np.ndarray) -> float:
        """The vertical ground force ``f_z`` (N) in stance at ``y``."""

    def stance_stats(self, t0: float, t1: float) -> tuple[float | None, float | None]:
        """The least ``f_z`` (N) and the time with ``f_z < 0`` (s) in the stance from ``t0`` to
        ``t1``, where the run is recorded, else ``(None, None)``."""

    def trajectory(self) -> Trajectory | None:
        """The recorded trajectory of everything run (None unrecorded)."""


class Engine(Protocol):
    """An engine of the hybrid system (times in s, tolerances solve_ivp's)."""

    def simulate(
        self,
        apex: np.ndarray,
        steps: int,
        *,
        rtol: float,
        atol: float,
        max_phase_time: float,
        leg_min: float,
        x0: float,
        max_calls: int,
        record: bool,
    ) -> Simulation | None:
        """``steps`` steps without a controller from the apex section state ``apex``."""

    def stepper(
        self, *, rtol: float, atol: float, max_phase_time: float, leg_min: float, max_calls: int
    ) -> Stepper | None:
        """The stepper of this model for the controller loop (unrecorded)."""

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

"""What happens between phases: the kinds of events, the reasons a hopper falls, and their records.

Times in s, energies in J, impulses in N s; states are full states ``[q, v]`` (2n,).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np


class Name(str, Enum):
    """A name that compares, prints and serializes as its plain string value."""

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class PhaseName(Name):
    """The two modes of the hybrid system: flight and stance."""

    FLIGHT = "flight"
    STANCE = "stance"


class EventKind(Name):
    """The discrete events of one step: touchdown (impact), liftoff (leg reset), apex (section);
    and the bottom of the stance (no reset), where only a controller acting there stops."""

    TOUCHDOWN = "touchdown"
    LIFTOFF = "liftoff"
    APEX = "apex"
    BOTTOM = "bottom"


class FallReason(Name):
    """Why a simulation ended before the steps asked for (docs/conventions.md, "Falls")."""

    TRUNK_ON_GROUND = "trunk_on_ground"
    """The base's ``z`` reached 0."""
    HIP_ON_GROUND = "hip_on_ground"
    """The hip (first joint below the trunk) reached the ground."""
    LEG_COLLAPSED = "leg_collapsed"
    """Hip to foot-centre distance below ``min_leg_length`` in stance."""
    NO_TOUCHDOWN = "no_touchdown"
    """No touchdown within ``max_phase_time``, or the foot at or below the ground at apex."""
    NO_LIFTOFF = "no_liftoff"
    """No liftoff within ``max_phase_time``."""
    NO_APEX = "no_apex"
    """No apex within ``max_phase_time``, or touchdown again before the apex."""
    NOT_FINITE = "not_finite"
    """A state that is not finite."""
    INTEGRATION_FAILED = "integration_failed"
    """solve_ivp gave up (step size too small)."""
    WORK_LIMIT = "work_limit"
    """A phase needed more right-hand side evaluations than ``max_phase_evaluations``."""
    GROUND_PULLS = "ground_pulls"
    """Unilateral contact only: a stance would start with a negative vertical ground force (just
    after the impact, or after a controller's change at touchdown or at the bottom)."""


@dataclass(frozen=True)
class Event:
    """A discrete event with the full state just before and just after its reset."""

    kind: EventKind
    t: float
    before: np.ndarray
    after: np.ndarray
    energy_before: float
    energy_after: float
    impulse: np.ndarray | None = None
    """Touchdown only: contact impulse ``Lambda`` (N s) in x and z."""

    @property
    def energy_change(self) -> float:
        """``energy_after - energy_before`` (J); never positive for touchdown and liftoff."""
        return self.energy_after - self.energy_before


@dataclass(frozen=True)
class Fall:
    """Why, when and where a simulation ended early."""

    reason: FallReason
    t: float
    phase: PhaseName
    message: str
    state: np.ndarray

"""What a body's stride records: its discrete events, its fall, the stride itself, and how one
contact mode's integration ended (``strides.py`` walks them; an engine integrates a mode).
Times in s, energies in J, impulses in N s; states are full states ``[q, v]`` (2n,)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BodyEvent:
    """A discrete event: ``kind`` (touchdown, liftoff or the section's kind), the feet it concerns
    (for a touchdown those that touched down; ``released`` those the impact set free), the full
    states before and after, their energies, the contact set after and the impulses (N s, x and
    z per foot of the impact's contact set). ``trigger`` is the foot whose guard fired;
    ``impacted`` a touchdown's contact set of the impact (before the feet it leaves pulling lift
    off)."""

    kind: str
    t: float
    feet: tuple[str, ...]
    before: np.ndarray
    after: np.ndarray
    energy_before: float
    energy_after: float
    mode: frozenset[str]
    released: tuple[str, ...] = ()
    impulses: Mapping[str, tuple[float, float]] | None = None
    trigger: str | None = None
    impacted: tuple[str, ...] = ()

    @property
    def energy_change(self) -> float:
        return self.energy_after - self.energy_before


@dataclass(frozen=True)
class BodyFall:
    """Why, when and in which mode a stride ended early."""

    reason: str
    t: float
    mode: frozenset[str]
    message: str
    state: np.ndarray


@dataclass(frozen=True)
class Stride:
    """One walk from a section to its next crossing: the events, start and end (time, full state
    and mode; the end before any relabeling), the fall if it fell, the right-hand sides taken and,
    recorded, the pieces ``(mode, solution)`` of the dense output."""

    events: tuple[BodyEvent, ...]
    t0: float
    y0: np.ndarray
    mode0: frozenset[str]
    t1: float
    y1: np.ndarray
    mode1: frozenset[str]
    fall: BodyFall | None
    nfev: int
    pieces: tuple[tuple[frozenset[str], object], ...] = ()

    @property
    def success(self) -> bool:
        return self.fall is None

    @property
    def period(self) -> float:
        return self.t1 - self.t0


@dataclass(frozen=True)
class ModeEnd:
    """How one mode's integration ended: ``status`` (``hit``, ``timeout``, ``failed``,
    ``work_limit``, ``redundant``), the time and state there, the guard hit (its position in the
    mode's guards), the right-hand sides taken, the recorded piece (an object with ``t`` and the
    dense output ``sol``) and the engine's message."""

    status: str
    t: float
    y: np.ndarray
    guard: int = -1
    nfev: int = 0
    piece: object | None = None
    message: str = ""

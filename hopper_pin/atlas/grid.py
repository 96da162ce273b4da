"""The grid of an atlas and its solver settings: the axes (a parameter's values, evenly or
geometrically spaced), the grid of two or three of them, whose first axis is continued and whose
others index the tasks, and the settings every slice is solved with."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from hopper_pin.errors import InputError
from hopper_pin.gaits.starts import ScanGrid
from hopper_pin.model.hopper import Hopper
from hopper_pin.model.varied import SPEED, Varied, numeric_parameters
from hopper_pin.settings import DEFAULT_ATOL, DEFAULT_MAX_SPEED_MISMATCH, DEFAULT_RTOL, MAX_SPEED

MAX_AXIS_POINTS = 10_000
MAX_GRID_POINTS = 10_000_000
MAX_AXES = 3


@dataclass(frozen=True)
class Axis:
    """One grid axis: ``count`` values of ``name`` (``speed`` or a numeric registry parameter)
    from ``start`` to ``stop``, evenly spaced or, with ``log``, geometrically."""

    name: str
    start: float
    stop: float
    count: int
    log: bool = False

    @property
    def values(self) -> np.ndarray:
        if self.count == 1:
            return np.array([self.start])
        space = np.geomspace if self.log else np.linspace
        return space(self.start, self.stop, self.count)

    @classmethod
    def parse(cls, text: str) -> Axis:
        """``NAME=START:STOP:COUNT[:log]`` or ``NAME=VALUE`` (one value)."""
        name, sep, spec = text.partition("=")
        name = name.strip()
        parts = [s.strip() for s in spec.split(":")]
        usage = f"--grid {text!r}: expected NAME=START:STOP:COUNT[:log] or NAME=VALUE"
        if not sep or not name:
            raise InputError(usage)
        log = len(parts) == 4 and parts[3] == "log"
        if len(parts) == 4 and not log:
            raise InputError(f"{usage} (the fourth field may only be 'log')")
        try:
            if len(parts) == 1:
                start = stop = float(parts[0])
                count = 1
            elif len(parts) in (3, 4):
                start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            else:
                raise ValueError
        except ValueError:
            raise InputError(usage) from None
        if not (math.isfinite(start) and math.isfinite(stop)):
            raise InputError(f"--grid {name}: expected finite numbers, got {start:g}, {stop:g}")
        if not 1 <= count <= MAX_AXIS_POINTS:
            raise InputError(f"--grid {name}: expected a count of 1..{MAX_AXIS_POINTS}, got {count}")
        if count > 1 and not start < stop:
            raise InputError(f"--grid {name}: expected START < STOP, got {start:g}, {stop:g}")
        if log and not start > 0:
            raise InputError(f"--grid {name}: a log axis needs START > 0, got {start:g}")
        return cls(name, start, stop, count, log)

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class AtlasGrid:
    """The grid: 2 or 3 axes with distinct names; the first is continued, the others index the
    tasks (C order: the last axis varies fastest)."""

    axes: tuple[Axis, ...]

    def __post_init__(self) -> None:
        names = [a.name for a in self.axes]
        if not 2 <= len(self.axes) <= MAX_AXES:
            raise InputError(f"--grid: expected 2 or 3 axes, got {len(self.axes)}")
        if len(set(names)) != len(names):
            raise InputError(f"--grid: each parameter once, got {', '.join(names)}")
        if self.axes[0].count < 2:
            raise InputError(f"--grid {names[0]}: the first axis is continued and needs a count >= 2")
        if self.size > MAX_GRID_POINTS:
            raise InputError(f"--grid: {self.size} points, expected at most {MAX_GRID_POINTS}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def size(self) -> int:
        return math.prod(a.count for a in self.axes)

    @property
    def tasks(self) -> int:
        return math.prod(a.count for a in self.axes[1:])

    def others(self, task: int) -> dict[str, float]:
        """The values of the axes after the first in task ``task``."""
        index = np.unravel_index(task, [a.count for a in self.axes[1:]])
        return {a.name: float(a.values[i]) for a, i in zip(self.axes[1:], index)}

    def check(self, hopper: Hopper) -> None:
        """Every axis names ``speed`` or a numeric registry parameter of the hopper, with values in
        range (a body's grid: ``BodyAtlasSpec.check``)."""
        for a in self.axes:
            varied = Varied(a.name)
            if not varied.known(hopper):
                raise InputError(
                    f"--grid {a.name}: expected {SPEED} or a numeric parameter, one of "
                    f"{', '.join(numeric_parameters(hopper))}"
                )
            if varied.on_section:
                if max(abs(a.start), abs(a.stop)) > MAX_SPEED:
                    raise InputError(f"--grid {a.name}: expected at most {MAX_SPEED:g} m/s in size")
            else:
                for v in (a.start, a.stop):
                    try:
                        hopper.with_parameters({a.name: v})
                    except ValueError as exc:
                        raise InputError(f"--grid {a.name}: the model refuses {v:g} ({exc})") from None

    def to_json(self) -> dict:
        return {"axes": [a.to_json() for a in self.axes]}


@dataclass(frozen=True)
class AtlasSettings:
    """Solver settings of every slice: integration tolerances, the fixed-point tolerance (on the
    residual ``max|P(x) - x|``), the continuation's steps (in the mixed units of the unknowns and
    the first axis; ``None``: from the slice's span), and a hopper's scan and passive-cycle bound
    (m/s; a body's search starts from its stored start and its bound is the whole section
    state's, ``BODY_MAX_MISMATCH``)."""

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    tol: float = 1e-10
    ds: float | None = None
    ds_min: float = 1e-5
    ds_max: float | None = None
    max_points: int = 200
    """Continuation points per direction and branch."""
    scan: ScanGrid = field(default_factory=ScanGrid)
    scan_candidates: int = 6
    max_iter: int = 15
    """Newton iterations per search start (quadratic convergence: a start that has not
    converged in 15 is not followed further)."""
    max_speed_mismatch: float = DEFAULT_MAX_SPEED_MISMATCH
    backend: str | None = None
    """Which implementation evaluates the return maps in the workers (``compiled.backend_name``;
    None: the worker's environment). Carried in the task, so that a remote Dask worker uses the
    driver's choice; not part of the fingerprint (the two agree to 1e-10)."""

    def to_json(self) -> dict:
        out = asdict(self)
        out.pop("backend")
        return out

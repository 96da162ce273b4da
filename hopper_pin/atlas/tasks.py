"""A gait atlas: every fixed point of the apex map over a grid of two or three parameters.

The grid's first axis is the continuation axis. Each line of the grid along it (one value of
every other axis) is one task, a *slice*: at the first grid value no branch has reached, the
gait search (``find_gait``: the model's stored guess, then a scan) looks for fixed points; each
one found is followed both ways by pseudo-arclength continuation
(:func:`~hopper_pin.continuation.engine.both_ways`) to the slice's ends, and wherever the branch
crosses a grid value the fixed point there is corrected by Newton's method at that value. Every
distinct fixed point of a cell is kept: a branch that folds back crosses a grid value twice, and
two branches can overlap. The search starts at the grid value nearest the model's own (where its
stored guess holds) and runs again only at grid values no branch crossed. The special
points of the slice's branches (LP, PD, NS, BP, SC, NG, EP) are rows of their own.

A task carries a :class:`~hopper_pin.model.hopper.HopperSpec` and plain settings, never a built model,
so it runs the same in this process, a process pool or on a Dask worker, and its rows (plain
dicts of numbers and strings, in a canonical order) do not depend on where it ran.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import asdict, dataclass, field

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.continuation import Branch, GaitBranch, both_ways, branch_rows, evaluate_point
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.errors import InputError
from hopper_pin.gaits.find import find_gait
from hopper_pin.gaits.newton_method import iterate
from hopper_pin.gaits.starts import ScanGrid
from hopper_pin.model.hopper import Hopper, HopperSpec
from hopper_pin.model.varied import SPEED, SPEED_UNIT, Varied, numeric_parameters, split
from hopper_pin.settings import (
    DEFAULT_ATOL,
    DEFAULT_MAX_SPEED_MISMATCH,
    DEFAULT_RTOL,
    DEFAULT_SPEED,
    MAX_SPEED,
    SCAN_GRIDS,
    NewtonOptions,
    Tolerances,
)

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
        """Every axis names ``speed`` or a numeric registry parameter, with values in range."""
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
    the first axis; ``None``: from the slice's span), the scan and the passive-cycle bound (m/s)."""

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


@dataclass(frozen=True)
class AtlasTask:
    """One slice: the robot, the grid, the settings and the task's index."""

    spec: HopperSpec
    grid: AtlasGrid
    settings: AtlasSettings
    index: int

    @property
    def cells(self) -> int:
        return self.grid.axes[0].count


SCANS = dict(zip(SCAN_GRIDS, (ScanGrid(), ScanGrid((0.02, 0.8, 5), (-3.0, 0.0, 4), (2.0, 14.0, 4)))))
"""Scan grids of the gait search where no branch reached: 441 or 80 return maps."""


def atlas_meta(hopper: Hopper, grid: AtlasGrid, settings: AtlasSettings) -> dict:
    """What an atlas store keeps beside its rows: the version, the robot, the grid, the settings,
    the units and the section's coordinates."""
    return {
        "version": __version__,
        "model": hopper.name,
        "source": hopper.source,
        "robot": hopper.spec.to_json(),
        "grid": grid.to_json(),
        "settings": settings.to_json(),
        "units": {**hopper.units, SPEED: SPEED_UNIT},
        "section": list(hopper.layout.section_names),
    }


def fingerprint(spec: HopperSpec, grid: AtlasGrid, settings: AtlasSettings) -> str:
    """SHA-256 of everything the table depends on: the robot file and its overrides, the grid,
    the solver settings and the package version."""
    key = {
        "robot": spec.sha256,
        "overrides": list(spec.overrides),
        "grid": grid.to_json(),
        "settings": settings.to_json(),
        "version": __version__,
    }
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()


# ---------------------------------------------------------------- one slice


def solve_slice(task: AtlasTask) -> list[dict]:
    """The rows of one slice: one per fixed point of a cell (``kind="cell"``), one per grid value
    without any (``kind="empty"``), one per special point of its branches (``kind="special"``).
    A slice that fails with an unexpected error gives one ``kind="error"`` row naming it, so that
    one bad slice does not end a long atlas (the command reports it and exits with status 1)."""
    try:
        return _solve_slice(task)
    except Exception as exc:  # noqa: BLE001 (recorded, reported, never hidden)
        return [{"task": task.index, **task.grid.others(task.index), "kind": "error", "cell": -1,
                 "solution": -1, "label": f"{type(exc).__name__}: {str(exc)[:300]}"}]  # fmt: skip


def _solve_slice(task: AtlasTask) -> list[dict]:
    grid, s = task.grid, task.settings
    axis = grid.axes[0]
    others = grid.others(task.index)
    hopper = task.spec.load()
    params, speed = split(others, DEFAULT_SPEED)
    if params:
        hopper = hopper.with_parameters(params)
    problem = GaitBranch(
        hopper, axis.name, speed, rtol=s.rtol, atol=s.atol, backend=dynamics_class(s.backend)
    )
    values = axis.values
    span = float(values[-1] - values[0])
    ds_max = s.ds_max if s.ds_max is not None else max(0.5, span / 10)
    ds = s.ds if s.ds is not None else min(ds_max, max(s.ds_min, span / (len(values) - 1) / 2))
    # continue one grid interval past each end so that the end values are crossed
    bounds = (values[0] - (values[1] - values[0]), values[-1] + (values[-1] - values[-2]))
    cells: dict[int, list[tuple[np.ndarray, object, int]]] = {i: [] for i in range(len(values))}
    specials = []
    branches = 0
    home = Varied(axis.name).value(hopper, hopper.guess, speed)
    for i in sorted(range(len(values)), key=lambda i: (abs(values[i] - home), i)):
        lam = values[i]
        if cells[i]:
            continue
        for apex in _search(hopper, axis.name, float(lam), speed, s):
            u0 = np.append(apex[problem.free], lam)
            if _known(cells[i], u0):
                continue
            branch = both_ways(
                problem, u0, ds=ds, ds_min=s.ds_min, ds_max=ds_max, max_points=s.max_points,
                bounds=bounds, tol=s.tol,
            )  # fmt: skip
            if not branch.points:
                continue
            for j, point in _crossings(problem, branch, values, s.tol):
                if not _known(cells[j], point.u):
                    cells[j].append((point.u, point, branches))
            specials += [
                (p, branches) for p in branch.points if p.label and values[0] <= p.parameter <= values[-1]
            ]
            branches += 1
    rows = []
    base = {"task": task.index, **others}
    for i, lam in enumerate(values):
        found = sorted(cells[i], key=lambda c: tuple(c[0]))
        if not found:
            rows.append(base | {"kind": "empty", "cell": i, axis.name: float(lam), "solution": -1})
        for n, (_, point, b) in enumerate(found):
            (row,) = branch_rows(problem, Branch([point]))
            rows.append(
                base | _tidy(row, axis.name) | {"kind": "cell", "cell": i, "solution": n, "branch": b}
            )
    for point, b in sorted(specials, key=lambda pb: (pb[0].parameter, pb[1])):
        (row,) = branch_rows(problem, Branch([point]))
        rows.append(
            base | _tidy(row, axis.name) | {"kind": "special", "cell": -1, "solution": -1, "branch": b}
        )
    return rows


def _tidy(row: dict, name: str) -> dict:
    """A branch row with the parameter as a column of its own name."""
    row = dict(row)
    del row["parameter"]
    row[name] = row.pop("value")
    return row


def _search(hopper: Hopper, name: str, lam: float, speed: float, s: AtlasSettings) -> list[np.ndarray]:
    """Apex states of the fixed points ``find_gait`` finds at ``name = lam`` (passive or not)."""
    hopper, speed = Varied(name).at(hopper, lam, speed)
    result = find_gait(
        hopper, speed, solver=NewtonOptions(tol=s.tol, max_iter=s.max_iter), tolerances=Tolerances(s.rtol, s.atol),
        scan_grid=s.scan, scan_candidates=s.scan_candidates, analysis="fixed_point",
        max_speed_mismatch=s.max_speed_mismatch, backend=s.backend,
    )  # fmt: skip
    return [fp.apex for fp in result.fixed_points]


def _known(found: list, u: np.ndarray, tol: float = 1e-6) -> bool:
    return any(np.abs(v - u).max() < tol for v, _, _ in found)


def _crossings(
    problem: GaitBranch, branch: Branch, values: np.ndarray, tol: float
) -> Iterator[tuple[int, object]]:
    """``(grid index, BranchPoint)`` wherever the branch passes a grid value: the point there,
    corrected at that value from the linear interpolation of the two branch points around it."""
    pts = branch.points
    for a, b in zip(pts, pts[1:] + [None]):
        lo, hi = (a.parameter, a.parameter) if b is None else sorted((a.parameter, b.parameter))
        for j in np.flatnonzero((values >= lo) & (values <= hi)):
            if b is not None and values[j] == b.parameter:
                continue  # b's own interval (or the end) takes it
            if b is None or b.parameter == a.parameter:
                guess = a.u.copy()
            else:
                f = (values[j] - a.parameter) / (b.parameter - a.parameter)
                guess = a.u + f * (b.u - a.u)
            guess[-1] = values[j]
            point = _correct(problem, guess, tol)
            if point is not None:
                yield int(j), point


def _correct(problem: GaitBranch, u: np.ndarray, tol: float, max_iter: int = 10):
    """Newton's method (full steps) on ``F(z, lam) = 0`` at fixed ``lam = u[-1]`` from ``u``; the
    BranchPoint or None."""
    lam = u[-1]

    def residual(z: np.ndarray) -> np.ndarray | None:
        return problem.residual(np.append(z, lam))

    def jacobian(z: np.ndarray) -> tuple[np.ndarray | None, int]:
        J = problem.jacobian(np.append(z, lam))
        return (None if J is None else J[:, :-1]), 1

    res = iterate(residual, jacobian, u[:-1], tol=tol, max_iter=max_iter)
    return evaluate_point(problem, np.append(res.u, lam), None, 1.0, res.nit, tol) if res.success else None


# ---------------------------------------------------------------- running the tasks

Progress = Callable[..., None]
"""``progress(cells done, cells in all, cycles=passive cycles found)``."""


def cycles_in(rows: Iterable[dict]) -> int:
    """Passive cycles among the rows (fixed points of cells with ``passive``)."""
    return sum(1 for r in rows if r.get("kind") == "cell" and r.get("passive"))


def run(
    tasks: list[AtlasTask],
    consume: Callable[[AtlasTask, list[dict]], None],
    executor: Executor | None = None,
    in_flight: int = 4,
    progress: Progress | None = None,
    total_cells: int | None = None,
    done_cells: int = 0,
    done_cycles: int = 0,
    work: Callable[[AtlasTask], list[dict]] = solve_slice,
) -> None:
    """Solve ``tasks`` and hand each one's rows to ``consume(task, rows)`` as they complete, in
    this process or on ``executor`` with at most ``in_flight`` tasks submitted at a time (memory
    stays flat however many tasks there are). ``total_cells``, ``done_cells`` and ``done_cycles``
    start the progress count (a resumed run)."""
    total = total_cells if total_cells is not None else sum(t.cells for t in tasks)
    cells, cycles = done_cells, done_cycles

    def finish(task: AtlasTask, rows: list[dict]) -> None:
        nonlocal cells, cycles
        consume(task, rows)
        cells += task.cells
        cycles += cycles_in(rows)
        if progress is not None:
            progress(cells, total, cycles=cycles)

    if executor is None:
        for task in tasks:
            finish(task, work(task))
        return
    queue = iter(tasks)
    running: dict[Future, AtlasTask] = {}
    try:
        while True:
            for task in queue:
                running[executor.submit(work, task)] = task
                if len(running) >= in_flight:
                    break
            if not running:
                return
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                finish(running.pop(fut), fut.result())
    finally:
        for fut in running:
            fut.cancel()

"""The slice of an atlas, for hoppers and bodies alike, and running the slices.

The grid's first axis is the continuation axis. Each line of the grid along it (one value of
every other axis) is one task, a *slice*: at the first grid value no branch has reached, the
robot's gait search looks for fixed points; each one found is followed both ways by
pseudo-arclength continuation (:func:`~hopper_pin.continuation.engine.both_ways`) to the slice's
ends, and wherever the branch crosses a grid value the fixed point there is corrected by Newton's
method at that value. Every distinct fixed point of a cell is kept: a branch that folds back
crosses a grid value twice, and two branches can overlap. The search starts at the grid value
nearest the robot's own (where its stored start holds) and runs again only at grid values no
branch crossed. The special points of the slice's branches are rows of their own.

What differs between a hopper and a body is a :class:`SliceProblem`: the branch problem along the
first axis, the robot's own value of it, the search at a grid value and the table row of a branch
point (``tasks.py`` for a hopper, ``body_tasks.py`` for a body). A task carries plain data (the
robot file's text and overrides, the grid, the settings), never a built model, so it runs the same
in this process, a process pool or on a Dask worker, and its rows (plain dicts of numbers and
strings, in a canonical order) do not depend on where it ran.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from typing import Protocol

import numpy as np

from hopper_pin.atlas.grid import AtlasGrid, AtlasSettings
from hopper_pin.continuation import Branch, BranchPoint, BranchProblem, both_ways, evaluate_point
from hopper_pin.gaits.newton_method import iterate

CYCLE_COLUMNS = ("passive", "periodic")
"""The row columns that say a cell's fixed point is a cycle: a hopper's ``passive`` (its forward
speed comes back), a body's ``periodic`` (its whole section state comes back)."""


class SliceProblem(Protocol):
    """What the slice needs of its robot: the branch problem along the first axis, the robot's own
    value of that axis (where the search starts), the search at a grid value, the branch as its
    special points are labelled and the table row of a branch point."""

    problem: BranchProblem
    home: float

    def search(self, value: float, nearby: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The points ``u = (z, value)`` of the fixed points found at the first axis's ``value``;
        ``nearby`` are the points of the nearest cells of the slice with any (a start)."""
        ...

    def labelled(self, branch: Branch) -> Branch: ...

    def row(self, point: BranchPoint) -> dict: ...


class SliceTask:
    """What :func:`run` and :func:`solve_slice` take of a task (a frozen dataclass with ``grid``,
    ``settings`` and ``index`` fields): its cells and its :class:`SliceProblem`, built where the
    task runs."""

    grid: AtlasGrid
    settings: AtlasSettings
    index: int

    @property
    def cells(self) -> int:
        return self.grid.axes[0].count

    def slice_problem(self) -> SliceProblem:
        raise NotImplementedError


def is_cycle(row: dict) -> bool:
    """Whether ``row`` is a cell's fixed point that is a cycle (:data:`CYCLE_COLUMNS`)."""
    return row.get("kind") == "cell" and any(bool(row.get(c)) for c in CYCLE_COLUMNS)


def cycles_in(rows: Iterable[dict]) -> int:
    """Cycles among the rows: fixed points of cells with ``passive`` (a hopper's) or ``periodic``
    (a body's)."""
    return sum(1 for r in rows if is_cycle(r))


def solve_slice(task: SliceTask) -> list[dict]:
    """The rows of one slice: one per fixed point of a cell (``kind="cell"``), one per grid value
    without any (``kind="empty"``), one per special point of its branches (``kind="special"``).
    A slice that fails with an unexpected error gives one ``kind="error"`` row naming it, so that
    one bad slice does not end a long atlas (the command reports it and exits with status 1)."""
    try:
        return slice_rows(task.slice_problem(), task.grid, task.settings, task.index)
    except Exception as exc:  # noqa: BLE001 (recorded, reported, never hidden)
        return [{"task": task.index, **task.grid.others(task.index), "kind": "error", "cell": -1,
                 "solution": -1, "label": f"{type(exc).__name__}: {str(exc)[:300]}"}]  # fmt: skip


def slice_rows(pieces: SliceProblem, grid: AtlasGrid, settings: AtlasSettings, index: int) -> list[dict]:
    """The rows of the slice ``index`` of ``grid`` (:func:`solve_slice`'s, without the error row)."""
    s, axis, problem = settings, grid.axes[0], pieces.problem
    values = axis.values
    span = float(values[-1] - values[0])
    ds_max = s.ds_max if s.ds_max is not None else max(0.5, span / 10, s.ds or 0.0)
    ds = s.ds if s.ds is not None else min(ds_max, max(s.ds_min, span / (len(values) - 1) / 2))
    # continue one grid interval past each end so that the end values are crossed
    bounds = (values[0] - (values[1] - values[0]), values[-1] + (values[-1] - values[-2]))
    cells: dict[int, list[tuple[np.ndarray, BranchPoint, int]]] = {i: [] for i in range(len(values))}
    specials = []
    branches = 0
    for i in sorted(range(len(values)), key=lambda i: (abs(values[i] - pieces.home), i)):
        if cells[i]:
            continue
        for u0 in pieces.search(float(values[i]), _nearby(cells, i)):
            if _known(cells[i], u0):
                continue
            branch = both_ways(
                problem, u0, ds=ds, ds_min=s.ds_min, ds_max=ds_max, max_points=s.max_points,
                bounds=bounds, tol=s.tol,
            )  # fmt: skip
            if not branch.points:
                continue
            branch = pieces.labelled(branch)
            for j, point in _crossings(problem, branch, values, s.tol):
                if not _known(cells[j], point.u):
                    cells[j].append((point.u, point, branches))
            specials += [
                (p, branches) for p in branch.points if p.label and values[0] <= p.parameter <= values[-1]
            ]
            branches += 1
    return _rows(pieces, cells, specials, values, axis.name, {"task": index, **grid.others(index)})


def _rows(pieces: SliceProblem, cells: dict, specials: list, values: np.ndarray, name: str, base: dict) -> list[dict]:  # fmt: skip
    """The slice's table: the cells in grid order (their fixed points sorted), then the special
    points along the first axis."""
    rows = []
    for i, lam in enumerate(values):
        found = sorted(cells[i], key=lambda c: tuple(c[0]))
        if not found:
            rows.append(base | {"kind": "empty", "cell": i, name: float(lam), "solution": -1})
        for n, (_, point, b) in enumerate(found):
            rows.append(
                base
                | _tidy(pieces.row(point), name)
                | {"kind": "cell", "cell": i, "solution": n, "branch": b}
            )
    for point, b in sorted(specials, key=lambda pb: (pb[0].parameter, pb[1])):
        rows.append(
            base
            | _tidy(pieces.row(point), name)
            | {"kind": "special", "cell": -1, "solution": -1, "branch": b}
        )
    return rows


def _tidy(row: dict, name: str) -> dict:
    """A branch row with the parameter as a column of its own name."""
    row = dict(row)
    del row["parameter"]
    row[name] = row.pop("value")
    return row


def _nearby(cells: dict[int, list], i: int) -> list[np.ndarray]:
    """The points of the nearest cells below and above ``i`` that hold any, the nearer first."""
    below = next((j for j in range(i - 1, -1, -1) if cells[j]), None)
    above = next((j for j in range(i + 1, len(cells)) if cells[j]), None)
    order = sorted((j for j in (below, above) if j is not None), key=lambda j: (abs(j - i), j))
    return [c[0] for j in order for c in sorted(cells[j], key=lambda c: tuple(c[0]))]


def _known(found: list, u: np.ndarray, tol: float = 1e-6) -> bool:
    return any(np.abs(v - u).max() < tol for v, _, _ in found)


def _crossings(
    problem: BranchProblem, branch: Branch, values: np.ndarray, tol: float
) -> Iterator[tuple[int, BranchPoint]]:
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


def _correct(problem: BranchProblem, u: np.ndarray, tol: float, max_iter: int = 10) -> BranchPoint | None:
    """Newton's method (full steps) on ``F(z, lam) = 0`` at fixed ``lam = u[-1]`` from ``u``; the
    BranchPoint or None."""
    lam = u[-1]

    def residual(z: np.ndarray) -> np.ndarray | None:
        return problem.residual(np.append(z, lam))

    def jacobian(z: np.ndarray) -> tuple[np.ndarray | None, int]:
        state = getattr(problem, "state_jacobian", None)  # F_z alone, where a problem has it cheaper
        J = state(np.append(z, lam)) if state is not None else problem.jacobian(np.append(z, lam))
        return (None if J is None else J[:, : len(z)]), 1

    res = iterate(residual, jacobian, u[:-1], tol=tol, max_iter=max_iter)
    return evaluate_point(problem, np.append(res.u, lam), None, 1.0, res.nit, tol) if res.success else None


# ---------------------------------------------------------------- running the tasks

Progress = Callable[..., None]
"""``progress(cells done, cells in all, cycles=cycles found)``."""


def run(
    tasks: list[SliceTask],
    consume: Callable[[SliceTask, list[dict]], None],
    executor: Executor | None = None,
    in_flight: int = 4,
    progress: Progress | None = None,
    total_cells: int | None = None,
    done_cells: int = 0,
    done_cycles: int = 0,
    work: Callable[[SliceTask], list[dict]] = solve_slice,
) -> None:
    """Solve ``tasks`` and hand each one's rows to ``consume(task, rows)`` as they complete, in
    this process or on ``executor`` with at most ``in_flight`` tasks submitted at a time (memory
    stays flat however many tasks there are). ``total_cells``, ``done_cells`` and ``done_cycles``
    start the progress count (a resumed run)."""
    total = total_cells if total_cells is not None else sum(t.cells for t in tasks)
    cells, cycles = done_cells, done_cycles

    def finish(task: SliceTask, rows: list[dict]) -> None:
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
    running: dict[Future, SliceTask] = {}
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

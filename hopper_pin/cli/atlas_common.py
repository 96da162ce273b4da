"""What ``hopper atlas`` does for hoppers and bodies alike: the command's settings, the checks of
the options they share, the run into the store (resumable) and the tables and maps at the end."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hopper_pin.cli.common import (
    UsageError,
    check_max_points,
    check_out,
    check_scheduler,
    executor,
    positive,
    progress_bar,
    workers,
)

if TYPE_CHECKING:
    from hopper_pin.atlas import AtlasGrid, AtlasSettings

IN_FLIGHT_PER_WORKER = 2


@dataclass(frozen=True)
class AtlasOptions:
    """The options every atlas has, checked: the grid, the continuation's first and largest
    steps (None: from the slice's span), the table formats, the output folder and where it runs."""

    grid: AtlasGrid
    ds: float | None
    ds_max: float | None
    formats: tuple[str, ...]
    out: Path
    workers: int
    scheduler: str | None


@dataclass(frozen=True)
class AtlasCommand:
    """What ``hopper atlas`` maps: the robot as its tasks carry it (``robot``, a ``HopperSpec`` or a
    ``BodyAtlasSpec``, and the tasks' class ``task``), the grid, the atlas's settings, the store's
    fingerprint and description, the maps' title and section coordinates, where it is stored and
    where it runs."""

    name: str
    body: bool
    robot: Any
    task: type
    grid: AtlasGrid
    settings: AtlasSettings
    fingerprint: str
    meta: dict
    title: str
    coordinates: tuple[str, ...]
    out: Path
    formats: tuple[str, ...]
    workers: int
    scheduler: str | None
    quiet: bool


def atlas_options(args: argparse.Namespace) -> AtlasOptions:
    """``--tol``, ``--max-points``, ``--ds``, ``--ds-max``, ``--export``, ``--workers``,
    ``--scheduler``, ``--grid`` and ``--out``, checked (UsageError naming the option)."""
    from hopper_pin.atlas import AtlasGrid, AtlasSettings, Axis

    positive("--tol", args.tol)
    check_max_points(args.max_points)
    ds_min = AtlasSettings().ds_min
    for name, value in (("--ds", args.ds), ("--ds-max", args.ds_max)):
        if value is not None and not (value >= ds_min and value < float("inf")):
            raise UsageError(f"{name}: expected an arclength step of at least {ds_min:g}, got {value}")
    if args.ds is not None and args.ds_max is not None and args.ds > args.ds_max:
        raise UsageError(f"--ds, --ds-max: expected ds <= ds-max, got {args.ds:g}, {args.ds_max:g}")
    formats = tuple(f.strip() for f in args.export.split(",") if f.strip())
    if not formats or any(f not in ("parquet", "csv") for f in formats):
        raise UsageError(f"--export {args.export!r}: expected parquet, csv or both (comma-separated)")
    count = workers(args.workers)
    if args.scheduler:
        check_scheduler(args.scheduler)
    if not args.grid:
        raise UsageError(
            "--grid: expected 2 or 3 axes, e.g. --grid speed=2:10:33 --grid hip.stiffness=1:100:25:log"
        )
    grid = AtlasGrid(tuple(Axis.parse(g) for g in args.grid))
    out = check_out(args.out)
    return AtlasOptions(grid, args.ds, args.ds_max, formats, out, count, args.scheduler)


def run(s: AtlasCommand) -> int:
    """Solve the slices not yet in the store, store each as it completes, then write the tables
    and maps and say what the atlas holds; 1 where a slice failed."""
    from hopper_pin.atlas import CYCLE_COLUMNS
    from hopper_pin.atlas import run as run_tasks
    from hopper_pin.io import AtlasStore

    grid = s.grid
    with AtlasStore(s.out, s.fingerprint, s.meta) as store:
        try:  # from here on an interrupted run can be resumed
            done = store.done()
            tasks = [s.task(s.robot, grid, s.settings, t) for t in range(grid.tasks) if t not in done]
            if done:
                print(f"resuming {store.path}: {len(done)} of {grid.tasks} slices stored, {len(tasks)} to go")
            started = time.perf_counter()

            def consume(task, rows: list[dict]) -> None:
                store.put(task.index, rows, time.perf_counter() - started)

            with (
                executor(s.scheduler, s.workers) as (pool, count),
                progress_bar(s.quiet, "atlas", "point") as progress,
            ):
                run_tasks(
                    tasks, consume, pool, in_flight=IN_FLIGHT_PER_WORKER * count, progress=progress,
                    total_cells=grid.size, done_cells=len(done) * grid.axes[0].count,
                    done_cycles=sum(store.count(**{c: True}) for c in CYCLE_COLUMNS),
                )  # fmt: skip
            rows = list(store.rows())
            written = _write_outputs(s, rows)
        except KeyboardInterrupt:
            print(
                f"interrupted: {len(store.done())} of {grid.tasks} slices stored in {store.path}; "
                "the same command resumes",
                file=sys.stderr,
            )
            raise
    print(summary(s, rows))
    for path in written:
        print(f"wrote {path}")
    errors = [r for r in rows if r["kind"] == "error"]
    if errors:
        first = errors[0]
        print(
            f"{len(errors)} slice(s) failed (kind=error rows), the first, task {first['task']}: {first['label']}",
            file=sys.stderr,
        )
        return 1
    return 0


def summary(s: AtlasCommand, rows: Sequence[dict]) -> str:
    """What the atlas holds, in one line: its fixed points, cycles (a hopper's passive cycles, a
    body's periodic gaits, how many stable and of which names) and special points."""
    from hopper_pin.atlas import is_cycle

    cells = [r for r in rows if r["kind"] == "cell"]
    cycles = [r for r in cells if is_cycle(r)]
    with_cycle = len({(r["task"], r["cell"]) for r in cycles})
    specials = sum(r["kind"] == "special" for r in rows)
    head = f"{s.name}: {s.grid.size} grid points, {len(cells)} fixed point(s), {len(cycles)} "
    if not s.body:
        return head + f"passive cycle(s) in {with_cycle} cell(s); {specials} special point(s)"
    names: dict[str, set] = {}
    for r in cycles:
        names.setdefault(r.get("gait") or "other", set()).add((r["task"], r["cell"]))
    gaits = ", ".join(f"{g} in {len(c)}" for g, c in sorted(names.items()))
    stable = sum(bool(r.get("stable")) for r in cycles)
    return head + (
        f"periodic gait(s) in {with_cycle} cell(s), {stable} stable" + (f" ({gaits})" if gaits else "")
        + f"; {specials} special point(s)"
    )  # fmt: skip


def _write_outputs(s: AtlasCommand, rows: list[dict]) -> list[Path]:
    from hopper_pin.io import write_table
    from hopper_pin.viz import atlas_html, gait_figures, map_figures, save

    written = write_table(rows, s.out / "atlas", s.formats)
    units = s.meta["units"]
    figs = map_figures(rows, s.grid, s.title, units, body=s.body)
    for k, fig in enumerate(figs):
        written += save(fig, s.out / ("map" if len(figs) == 1 else f"map_{k}"), ["png", "pdf"])
    if s.body:
        figs = gait_figures(rows, s.grid, s.title, units)
        for k, fig in enumerate(figs):
            written += save(fig, s.out / ("gaits" if len(figs) == 1 else f"gaits_{k}"), ["png", "pdf"])
    try:
        written.append(
            atlas_html(rows, s.grid, s.title, units, s.coordinates, s.out / "atlas.html", body=s.body)
        )
    except ImportError:
        print("note: no atlas.html (pip install 'hopper-pin[atlas]' for plotly)", file=sys.stderr)
    return written

"""``hopper atlas``: every fixed point over a parameter grid, on a process pool or a Dask cluster.

Results go into ``OUT/atlas.sqlite`` as each task (a slice along the first ``--grid`` axis)
completes; the same command run again resumes. At the end it writes the tidy table
(``atlas.parquet``, ``atlas.csv``), the interactive page ``atlas.html`` and the static maps
``map.png`` and ``map.pdf`` (``map_K`` per value of a third axis).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.cli.common import (
    MapOptions,
    UsageError,
    add_max_points,
    add_out,
    add_scheduler,
    add_tol,
    add_workers,
    check_max_points,
    check_out,
    check_scheduler,
    check_shared,
    executor,
    load_hopper,
    positive,
    progress_bar,
    shared_options,
    workers,
)
from hopper_pin.settings import SCAN_GRIDS

if TYPE_CHECKING:
    from hopper_pin.atlas import AtlasGrid, AtlasSettings
    from hopper_pin.model import Hopper

IN_FLIGHT_PER_WORKER = 2


@dataclass(frozen=True)
class AtlasCommand:
    """What ``hopper atlas`` maps: the robot, the grid, the atlas's settings, where it is stored
    and where it runs."""

    hopper: Hopper
    grid: AtlasGrid
    settings: AtlasSettings
    maps: MapOptions
    out: Path
    formats: tuple[str, ...]
    workers: int
    scheduler: str | None
    quiet: bool


def add_parser(sub) -> None:
    p = sub.add_parser(
        "atlas",
        parents=[shared_options(json_output=False, progress=True)],
        help="every fixed point over a grid of 2 or 3 parameters (resumable; process pool or Dask)",
        description="Map the fixed points of the apex map over a grid: each line along the first "
        "--grid axis is continued from the cycles a search finds; results are stored as they arrive "
        "and the same command resumes after a kill.",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=START:STOP:COUNT[:log]",
        help="an axis: speed or a registry parameter; give 2 or 3, the first is continued "
        "(e.g. --grid speed=2:10:33 --grid hip.stiffness=1:100:25:log)",
    )
    add_out(p, "atlas", "atlas.sqlite, the tables, atlas.html and the maps")
    add_workers(p, "the slices")
    add_scheduler(p, "the slices")
    add_tol(p)
    p.add_argument(
        "--scan", choices=SCAN_GRIDS, default=SCAN_GRIDS[0], help="scan grid where no branch reached"
    )
    add_max_points(p)
    p.add_argument(
        "--export",
        default="parquet,csv",
        help="table formats written at the end, comma-separated: parquet, csv (default both)",
    )
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> AtlasCommand:
    from hopper_pin.atlas import SCANS, AtlasGrid, AtlasSettings, Axis
    from hopper_pin.engine import backend_name

    maps = check_shared(args)
    positive("--tol", args.tol)
    check_max_points(args.max_points)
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
    hopper = load_hopper(args, "utcs")
    grid.check(hopper)
    atlas = AtlasSettings(
        rtol=maps.rtol, atol=maps.atol, tol=args.tol, max_points=args.max_points, scan=SCANS[args.scan],
        backend=backend_name(maps.backend),
    )  # fmt: skip
    return AtlasCommand(hopper, grid, atlas, maps, out, formats, count, args.scheduler, args.quiet)


def run(s: AtlasCommand) -> int:
    from hopper_pin.atlas import AtlasTask, atlas_meta, fingerprint
    from hopper_pin.atlas import run as run_tasks
    from hopper_pin.io import AtlasStore

    spec, grid = s.hopper.spec, s.grid
    meta = atlas_meta(s.hopper, grid, s.settings)
    with AtlasStore(s.out, fingerprint(spec, grid, s.settings), meta) as store:
        try:  # from here on an interrupted run can be resumed
            done = store.done()
            tasks = [AtlasTask(spec, grid, s.settings, t) for t in range(grid.tasks) if t not in done]
            if done:
                print(f"resuming {store.path}: {len(done)} of {grid.tasks} slices stored, {len(tasks)} to go")
            started = time.perf_counter()

            def consume(task: AtlasTask, rows: list[dict]) -> None:
                store.put(task.index, rows, time.perf_counter() - started)

            with (
                executor(s.scheduler, s.workers) as (pool, count),
                progress_bar(s.quiet, "atlas", "point") as progress,
            ):
                run_tasks(
                    tasks, consume, pool, in_flight=IN_FLIGHT_PER_WORKER * count, progress=progress,
                    total_cells=grid.size, done_cells=len(done) * grid.axes[0].count,
                    done_cycles=store.count(passive=True),
                )  # fmt: skip
            rows = list(store.rows())
            written = _write_outputs(s.out, rows, grid, meta, s.formats)
        except KeyboardInterrupt:
            print(
                f"interrupted: {len(store.done())} of {grid.tasks} slices stored in {store.path}; "
                "the same command resumes",
                file=sys.stderr,
            )
            raise
    fixed = sum(r["kind"] == "cell" for r in rows)
    cycles = sum(r["kind"] == "cell" and bool(r.get("passive")) for r in rows)
    with_cycle = len({(r["task"], r["cell"]) for r in rows if r["kind"] == "cell" and r.get("passive")})
    print(
        f"{s.hopper.name}: {grid.size} grid points, {fixed} fixed point(s), {cycles} passive cycle(s) "
        f"in {with_cycle} cell(s); {sum(r['kind'] == 'special' for r in rows)} special point(s)"
    )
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


def _write_outputs(
    out: Path, rows: list[dict], grid: AtlasGrid, meta: dict, formats: tuple[str, ...]
) -> list[Path]:
    from hopper_pin.io import write_table
    from hopper_pin.viz import atlas_html, map_figures, save

    written = write_table(rows, out / "atlas", formats)
    title = f"{meta['model'].upper()} atlas"
    units = meta["units"]
    figs = map_figures(rows, grid, title, units)
    for k, fig in enumerate(figs):
        written += save(fig, out / ("map" if len(figs) == 1 else f"map_{k}"), ["png", "pdf"])
    try:
        written.append(atlas_html(rows, grid, title, units, meta["section"], out / "atlas.html"))
    except ImportError:
        print("note: no atlas.html (pip install 'hopper-pin[atlas]' for plotly)", file=sys.stderr)
    return written

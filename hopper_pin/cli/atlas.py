"""``hopper atlas``: every fixed point over a parameter grid, on a process pool or a Dask cluster.

Results go into ``OUT/atlas.sqlite`` as each task (a slice along the first ``--grid`` axis)
completes; the same command run again resumes. At the end it writes the tidy table
(``atlas.parquet``, ``atlas.csv``), the interactive page ``atlas.html`` and the static maps
``map.png`` and ``map.pdf`` (``map_K`` per value of a third axis).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager
from pathlib import Path

from hopper_pin._version import __version__
from hopper_pin.atlas.run import AtlasGrid, AtlasSettings, AtlasTask, Axis, fingerprint, run
from hopper_pin.atlas.store import AtlasStore
from hopper_pin.engine.compiled import backend_name
from hopper_pin.gaits.scan import ScanGrid

SCANS = {"default": ScanGrid(), "coarse": ScanGrid((0.02, 0.8, 5), (-3.0, 0.0, 4), (2.0, 14.0, 4))}
"""Scan grids of the gait search where no branch reached: 441 or 80 return maps."""
IN_FLIGHT_PER_WORKER = 2
LOCAL_DASHBOARD = "127.0.0.1:8787"


def add_parser(sub, common) -> None:
    """``hopper atlas`` on the subparsers ``sub``; ``common`` builds the shared options."""
    p = sub.add_parser(
        "atlas",
        parents=[common(json_output=False, progress=True)],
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
    p.add_argument("--out", default="atlas", help="output folder (default ./atlas)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local processes (default and at most: the machine's cores; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="a Dask scheduler tcp://HOST:PORT, or 'local' for a Dask LocalCluster on 127.0.0.1 "
        f"(dashboard on http://{LOCAL_DASHBOARD} when free)",
    )
    p.add_argument("--tol", type=float, default=1e-10, help="fixed-point residual tolerance (default 1e-10)")
    p.add_argument(
        "--scan", choices=tuple(SCANS), default="default", help="scan grid where no branch reached"
    )
    p.add_argument(
        "--max-points", type=int, default=200, help="continuation points per direction (default 200)"
    )
    p.add_argument(
        "--export",
        default="parquet,csv",
        help="table formats written at the end, comma-separated: parquet, csv (default both)",
    )
    p.set_defaults(run=_atlas, default_model="utcs")


def _atlas(args: argparse.Namespace) -> int:
    from hopper_pin.cli.main import UsageError, _bar, _check_common, _load, _positive

    _check_common(args)
    _positive("--tol", args.tol)
    if not 1 <= args.max_points <= 10_000:
        raise UsageError(f"--max-points: expected 1..10000, got {args.max_points}")
    formats = tuple(f.strip() for f in args.export.split(",") if f.strip())
    if not formats or any(f not in ("parquet", "csv") for f in formats):
        raise UsageError(f"--export {args.export!r}: expected parquet, csv or both (comma-separated)")
    local = _local_workers(args.workers)
    if not args.grid:
        raise UsageError(
            "--grid: expected 2 or 3 axes, e.g. --grid speed=2:10:33 --grid hip.stiffness=1:100:25:log"
        )
    grid = AtlasGrid(tuple(Axis.parse(g) for g in args.grid))
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    hopper = _load(args, args.default_model)
    grid.check(hopper)
    settings = AtlasSettings(
        rtol=args.rtol, atol=args.atol, tol=args.tol, max_points=args.max_points, scan=SCANS[args.scan],
        backend=backend_name(args.backend),
    )  # fmt: skip
    spec = hopper.spec
    key = fingerprint(spec, grid, settings)
    meta = {
        "version": __version__,
        "model": hopper.name,
        "source": hopper.source,
        "robot": spec.to_json(),
        "grid": grid.to_json(),
        "settings": settings.to_json(),
        "units": {**hopper.units, "speed": "m/s"},
        "section": list(hopper.layout.section_names),
    }
    if args.dry_run:
        return 0
    with AtlasStore(out, key, meta) as store:
        try:  # from here on an interrupted run can be resumed
            done = store.done()
            tasks = [AtlasTask(spec, grid, settings, t) for t in range(grid.tasks) if t not in done]
            if done:
                print(f"resuming {store.path}: {len(done)} of {grid.tasks} slices stored, {len(tasks)} to go")
            cells = grid.axes[0].count
            started = time.perf_counter()

            def consume(task: AtlasTask, rows: list[dict]) -> None:
                store.put(task.index, rows, time.perf_counter() - started)

            with (
                _executor(args, local) as (executor, workers),
                _bar(args.quiet, "atlas", "point") as progress,
            ):
                run(
                    tasks, consume, executor, in_flight=IN_FLIGHT_PER_WORKER * workers, progress=progress,
                    total_cells=grid.size, done_cells=len(done) * cells, done_cycles=store.count(passive=True),
                )  # fmt: skip
            rows = list(store.rows())
            written = _write_outputs(out, rows, grid, meta, formats)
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
        f"{hopper.name}: {grid.size} grid points, {fixed} fixed point(s), {cycles} passive cycle(s) "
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


def check_scheduler(address: str) -> str:
    """``--scheduler``'s address, UsageError unless tcp://HOST:PORT, tls://HOST:PORT or local."""
    from hopper_pin.cli.main import UsageError

    if address != "local" and not address.startswith(("tcp://", "tls://")):
        raise UsageError(f"--scheduler {address!r}: expected tcp://HOST:PORT, tls://HOST:PORT or local")
    return address


@contextmanager
def _executor(args: argparse.Namespace, local: int) -> Iterator[tuple[Executor | None, int]]:
    """The executor and its number of workers: a Dask client's for ``--scheduler`` (``local``
    workers for a LocalCluster), else a process pool of ``local`` workers (None, run here, for
    one)."""
    from hopper_pin.cli.main import UsageError, _pool

    if args.scheduler:
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UsageError("--scheduler: needs Dask (pip install 'hopper-pin[dask]')") from None
        cluster = None
        if args.scheduler == "local":
            cluster = LocalCluster(
                n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
                dashboard_address=LOCAL_DASHBOARD, silence_logs=40,
            )  # fmt: skip
            address = cluster.scheduler_address
        else:
            address = check_scheduler(args.scheduler)
        try:
            client = Client(address, timeout="15s")
        except (OSError, TimeoutError) as exc:
            if cluster is not None:
                cluster.close()
            raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None
        try:
            n = max(1, len(client.scheduler_info().get("workers", {})))
            link = client.dashboard_link if cluster is not None else ""
            print(f"Dask scheduler {address}, {n} worker(s)" + (f"; dashboard {link}" if link else ""))
            yield client.get_executor(), n
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return
    with _pool(local) as pool:
        yield pool, local


def _local_workers(requested: int | None) -> int:
    """Worker processes on this machine: ``--workers``, at most (and by default) its cores."""
    from hopper_pin.cli.main import _workers

    n, note = _workers(requested, default=os.cpu_count() or 1)
    if note:
        print(note, file=sys.stderr)
    return n


def _write_outputs(
    out: Path, rows: list[dict], grid: AtlasGrid, meta: dict, formats: tuple[str, ...]
) -> list[Path]:
    from hopper_pin.io.results import write_table
    from hopper_pin.viz.atlas_plots import atlas_html, map_figures
    from hopper_pin.viz.plots import save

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

"""``hopper atlas``: every fixed point over a parameter grid, on a process pool or a Dask cluster,
for a hopper or a body with several feet (``body_atlas.py``).

Results go into ``OUT/atlas.sqlite`` as each task (a slice along the first ``--grid`` axis)
completes; the same command run again resumes. At the end it writes the tidy table
(``atlas.parquet``, ``atlas.csv``), the interactive page ``atlas.html`` and the static maps
``map.png`` and ``map.pdf`` (``map_K`` per value of a third axis; a body's gait maps
``gaits.png`` and ``gaits.pdf`` too).
"""

from __future__ import annotations

import argparse

from hopper_pin.cli import atlas_common, body_atlas
from hopper_pin.cli.atlas_common import AtlasCommand, atlas_options
from hopper_pin.cli.body_continue import add_body_options
from hopper_pin.cli.common import (
    add_max_points,
    add_out,
    add_scheduler,
    add_tol,
    add_workers,
    check_shared,
    hopper_options,
    load_hopper,
    robot_description,
    shared_options,
)
from hopper_pin.settings import SCAN_GRIDS


def add_parser(sub) -> None:
    p = sub.add_parser(
        "atlas",
        parents=[shared_options(json_output=False, progress=True)],
        help="every fixed point over a grid of 2 or 3 parameters (resumable; process pool or Dask)",
        description="Map the fixed points of the apex map (a body's stride map) over a grid: each line "
        "along the first --grid axis is continued from the cycles a search finds; results are stored as "
        "they arrive and the same command resumes after a kill.",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=START:STOP:COUNT[:log]",
        help="an axis: speed or a registry parameter (a body's: several joined by commas move together); "
        "give 2 or 3, the first is continued (e.g. --grid speed=2:10:33 --grid hip.stiffness=1:100:25:log)",
    )
    add_out(p, "atlas", "atlas.sqlite, the tables, atlas.html and the maps")
    add_workers(p, "the slices")
    add_scheduler(p, "the slices")
    add_tol(p)
    p.add_argument(
        "--scan",
        choices=SCAN_GRIDS,
        default=None,
        help="a hopper's scan grid where no branch reached: default (441 return maps, the default) or coarse (80)",
    )
    add_max_points(p)
    p.add_argument(
        "--ds",
        type=float,
        default=None,
        help="first continuation step, an arclength in the unknowns' and the first axis's units "
        "(default: from the axis's spacing)",
    )
    p.add_argument(
        "--ds-max", type=float, default=None, help="largest continuation step (default: from the axis's span)"
    )
    p.add_argument(
        "--export",
        default="parquet,csv",
        help="table formats written at the end, comma-separated: parquet, csv (default both)",
    )
    p.add_argument(
        "--guess",
        default=None,
        help="a body's start: its section state, or a find-gait --json result of the body (default: the "
        "file's stored start)",
    )
    add_body_options(p)
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> AtlasCommand:
    """A hopper's atlas from the options (a body's: ``body_atlas.settings``)."""
    from hopper_pin.atlas import SCANS, AtlasSettings, AtlasTask, atlas_meta, fingerprint
    from hopper_pin.engine import backend_name

    desc = robot_description(args, "utcs")
    if desc.is_body:
        return body_atlas.settings(args, desc)
    hopper_options(args, ("fix", "guess"))
    maps = check_shared(args)
    options = atlas_options(args)
    hopper = load_hopper(args, "utcs")
    grid = options.grid
    grid.check(hopper)
    atlas = AtlasSettings(
        rtol=maps.rtol, atol=maps.atol, tol=args.tol, ds=options.ds, ds_max=options.ds_max,
        max_points=args.max_points, scan=SCANS[args.scan or SCAN_GRIDS[0]], backend=backend_name(maps.backend),
    )  # fmt: skip
    meta = atlas_meta(hopper, grid, atlas)
    return AtlasCommand(
        hopper.name, False, hopper.spec, AtlasTask, grid, atlas, fingerprint(hopper.spec, grid, atlas), meta,
        f"{meta['model'].upper()} atlas", tuple(meta["section"]), options.out, options.formats, options.workers,
        options.scheduler, args.quiet,
    )  # fmt: skip


def run(s: AtlasCommand) -> int:
    """The atlas of a hopper or a body (``atlas_common.run``)."""
    return atlas_common.run(s)

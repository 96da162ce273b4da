"""``hopper continue``: a gait followed through a parameter by pseudo-arclength continuation, with
its special points, and branch switching at a branch point or a period doubling."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.cli import body_continue
from hopper_pin.cli.body_continue import BodyContinueSettings, add_body_options
from hopper_pin.cli.common import (
    MapOptions,
    NoResult,
    UsageError,
    add_guess,
    add_max_points,
    add_out,
    add_speed,
    check_max_points,
    check_out,
    check_shared,
    check_speed,
    guess,
    hopper_options,
    load_hopper,
    passive_cycle,
    progress_bar,
    robot_description,
    shared_options,
)

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.continuation import DoubledGaitBranch, GaitBranch
    from hopper_pin.model import Hopper


@dataclass(frozen=True)
class ContinueSettings:
    """What ``hopper continue`` follows: the robot, the parameter, the branch problem (of period 1
    or 2), the start (a restart point ``u0`` with its label, or a gait to search from ``guess``)
    and the steps."""

    hopper: Hopper
    parameter: str
    speed: float
    problem: GaitBranch | DoubledGaitBranch
    u0: np.ndarray | None
    label: str
    switch: bool
    guess: np.ndarray | None
    direction: str
    ds: float
    ds_min: float
    ds_max: float
    max_points: int
    bounds: tuple[float, float]
    out: Path
    maps: MapOptions
    quiet: bool


def add_parser(sub) -> None:
    p = sub.add_parser(
        "continue",
        parents=[shared_options(json_output=False, progress=True)],
        help="follow a gait through a parameter (pseudo-arclength continuation)",
        description="Follow a passive gait through a parameter by pseudo-arclength continuation, with "
        "folds (LP), period doublings (PD), Neimark-Sacker points (NS), branch points (BP) and "
        "stability changes (SC) located.",
    )
    p.add_argument("--param", help="the parameter: speed or a registry name (e.g. hip.stiffness)")
    p.add_argument(
        "--restart",
        metavar="FILE",
        help="continue from a restart_*.json point an earlier run wrote (robot, parameter, point)",
    )
    p.add_argument(
        "--switch",
        action="store_true",
        help="with --restart at a BP or PD point: follow the crossing branch (BP) or the period-2 "
        "branch (PD: two steps with the energy restored at the middle apex) instead",
    )
    add_speed(p, bodies=True)
    add_guess(p)
    add_body_options(p)
    p.add_argument("--direction", choices=("both", "up", "down"), default="both", help="default both")
    p.add_argument("--ds", type=float, default=0.05, help="first arclength step (default 0.05)")
    p.add_argument("--ds-min", type=float, default=1e-5, help="smallest step (default 1e-5)")
    p.add_argument("--ds-max", type=float, default=0.5, help="largest step (default 0.5)")
    add_max_points(p)
    p.add_argument("--from", dest="lower", type=float, default=-math.inf, help="lowest parameter value")
    p.add_argument("--to", dest="upper", type=float, default=math.inf, help="highest parameter value")
    add_out(p, "branch", "branch.csv, branch.json, branch.png")
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> ContinueSettings | BodyContinueSettings:
    desc = robot_description(args, "utcs") if not args.restart else None
    if desc is not None and desc.is_body:
        return body_continue.settings(args, desc)
    args.speed = hopper_options(args, ("fix",))[0]
    maps = check_shared(args)
    check_speed(args.speed)
    if not 0 < args.ds_min <= args.ds <= args.ds_max <= 10:
        raise UsageError(
            f"--ds-min, --ds, --ds-max: expected 0 < ds-min <= ds <= ds-max <= 10, got {args.ds_min:g}, {args.ds:g}, {args.ds_max:g}"
        )
    check_max_points(args.max_points)
    if not args.lower < args.upper:
        raise UsageError(f"--from, --to: expected from < to, got {args.lower:g}, {args.upper:g}")
    out = check_out(args.out)
    label, steps, u0 = "", 1, None
    if args.restart:
        hopper, param, speed, u0, label, steps = _read_restart(args.restart, args.param)
        if args.switch and (label not in ("BP", "PD") or steps != 1):
            raise UsageError(
                f"--switch: the restart point is {label or 'a regular point'} of a period-{steps} branch, "
                "expected BP or PD of a period-1 branch"
            )
    elif args.switch:
        raise UsageError("--switch: needs --restart FILE of a BP or PD point")
    else:
        if not args.param:
            raise UsageError("--param: required (or --restart FILE)")
        hopper, param, speed = load_hopper(args, "utcs"), args.param, args.speed
    from hopper_pin.continuation import DoubledGaitBranch, GaitBranch

    problem = (DoubledGaitBranch if steps == 2 else GaitBranch)(hopper, param, speed, **_map_options(maps))
    start = guess(args.guess, hopper) if args.guess else None
    return ContinueSettings(
        hopper, param, speed, problem, u0, label, args.switch, start, args.direction, args.ds, args.ds_min,
        args.ds_max, args.max_points, (args.lower, args.upper), out, maps, args.quiet,
    )  # fmt: skip


def run(s: ContinueSettings | BodyContinueSettings) -> int:
    if isinstance(s, BodyContinueSettings):
        return body_continue.run(s)
    from hopper_pin.continuation import both_ways, branch_rows, continue_branch, switch_gait_branch

    problem = s.problem
    u0 = s.u0
    if u0 is None:
        start = passive_cycle(s.hopper, s.speed, s.maps, s.quiet, "search", s.guess)
        if not start.success:
            raise NoResult(f"no passive cycle to start from ({start.message})")
        u0 = problem.start(start.x)
    options = {
        "ds": s.ds,
        "ds_min": s.ds_min,
        "ds_max": s.ds_max,
        "max_points": s.max_points,
        "bounds": s.bounds,
    }
    with progress_bar(s.quiet, "continue") as progress:
        if s.switch:
            problem, branch = switch_gait_branch(
                s.hopper, s.parameter, s.speed, u0, s.label, map_options=_map_options(s.maps),
                progress=progress, **options,
            )  # fmt: skip
        elif s.direction == "both":
            branch = both_ways(problem, u0, progress=progress, **options)
        else:
            direction = 1.0 if s.direction == "up" else -1.0
            branch = continue_branch(problem, u0, direction=direction, progress=progress, **options)
    if not branch.points:
        raise NoResult(f"nothing to continue: {branch.message}")
    rows = branch_rows(problem, branch)
    written = _write_branch(s.out, rows, branch.message, problem, s.hopper)
    written += _write_restarts(s.out, branch, problem, s.hopper)
    values = [r["value"] for r in rows]
    print(
        f"{s.hopper.name}: {len(rows)} points"
        + (" of a period-2 branch" if problem.steps == 2 else "")
        + f", {s.parameter} from {min(values):.6g} to {max(values):.6g} ({branch.message}); bilateral contact "
        "(the stance accepts any force: NG marks where the ground starts to pull)"
    )
    for r in rows:
        if r["label"]:
            print(
                f"  {r['label']:>2} at {s.parameter} = {r['value']:.10g}: {r['unstable']} multiplier(s) outside the unit circle"
            )
    for path in written:
        print(f"wrote {path}")
    return 0


def _map_options(maps: MapOptions) -> dict:
    """The branch problems' return-map options: the tolerances and the engine's dynamics class."""
    from hopper_pin.engine import backend

    return {"rtol": maps.rtol, "atol": maps.atol, "backend": backend(maps.backend)}


def _write_restarts(out: Path, branch, problem, hopper: Hopper) -> list[Path]:
    """``restart_<k>_<label>.json`` for every labelled point: the robot, the parameter and the
    point, for ``--restart``."""
    from hopper_pin.io import branch_point_to_json, write

    return [
        write(out / f"restart_{k:03d}_{p.label}.json", branch_point_to_json(hopper, problem, p))
        for k, p in enumerate(branch.points)
        if p.label
    ]


def _read_restart(path: str, param: str | None) -> tuple[Hopper, str, float, np.ndarray, str, int]:
    """The hopper (from the embedded robot), parameter, speed, point, label and map steps (2 on
    a period-2 branch) of a restart file."""
    from hopper_pin.io import branch_point_from_json, read_json

    hopper, name, speed, u, label, steps = branch_point_from_json(
        read_json(path, "--restart"), f"--restart {path}"
    )
    if param and param != name:
        raise UsageError(f"--param {param}: the restart file continues {name}")
    return hopper, name, speed, u, label, steps


def _write_branch(out: Path, rows: list[dict], message: str, problem, hopper: Hopper) -> list[Path]:
    """branch.csv and branch.parquet (one row per point; Parquet with pyarrow installed),
    branch.json (the rows, the robot, the message), the branch diagram and the multipliers against
    the parameter (PNG and PDF)."""
    from hopper_pin.io import branch_to_json, write, write_table
    from hopper_pin.viz import branch_figure, multipliers_figure, save

    out.mkdir(parents=True, exist_ok=True)
    written = write_table(rows, out / "branch")
    written.append(write(out / "branch.json", branch_to_json(hopper, problem, message, rows)))
    title = f"{hopper.name.upper()}: branch in {problem.parameter}"
    written += save(branch_figure(rows, problem.parameter, title), out / "branch", ["png", "pdf"])
    written += save(multipliers_figure(rows, problem.parameter, title), out / "multipliers", ["png", "pdf"])
    return written

"""``hopper find-gait``: a passive limit cycle by Newton's method on the apex Poincare map (a hopper), or
on a body's section (several feet, ``body_gait.py``)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli import body_gait
from hopper_pin.cli.body_continue import add_body_options
from hopper_pin.cli.body_gait import BodyGaitSettings
from hopper_pin.cli.common import (
    MapOptions,
    UsageError,
    add_guess,
    add_monodromy,
    add_speed,
    add_tol,
    add_workers,
    check_shared,
    check_speed,
    guess,
    hopper_options,
    load_hopper,
    pool,
    positive,
    progress_bar,
    robot_description,
    shared_options,
    workers,
)
from hopper_pin.settings import (
    ANALYSES,
    BODY_MAX_MISMATCH,
    DEFAULT_EPS,
    DEFAULT_MAX_SPEED_MISMATCH,
    MAX_SCAN_POINTS,
    SCAN_CANDIDATES,
    SCAN_POINTS,
    NewtonOptions,
)

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.model import Hopper


@dataclass(frozen=True)
class FindGaitSettings:
    """What ``hopper find-gait`` searches: the robot, the section's fixed and free coordinates,
    Newton's settings and the analysis (``hopper_pin.gaits.find_gait``'s arguments)."""

    hopper: Hopper
    speed: float
    guess: np.ndarray | None
    free: tuple[str, ...]
    fix: Mapping[str, float]
    solver: NewtonOptions
    maps: MapOptions
    analysis: str
    max_speed_mismatch: float
    monodromy: str
    workers: int
    quiet: bool
    json: str | None


def add_parser(sub) -> None:
    p = sub.add_parser(
        "find-gait",
        parents=[shared_options(progress=True)],
        help="find a passive limit cycle",
        description="Find a passive limit cycle by Newton's method on a Poincare map: a hopper's apex map, or a "
        "body's stride map on its section (from the file's stored start, --guess, or a scan of the section).",
    )
    add_speed(p, bodies=True)
    add_guess(p)
    add_body_options(
        p,
        fix_help="also hold a section coordinate fixed (a hopper's: z, theta, phi, thetadot, phidot, xdot being "
        "--speed; a body's: any of its section's, energy=E the energy in J)",
    )

    p.add_argument(
        "--free",
        action="append",
        default=[],
        metavar="PARAM",
        help="add a parameter to the unknowns (e.g. hip.stiffness)",
    )
    p.add_argument("--rho", type=float, default=1.0, help="Newton relaxation 0 < rho <= 1 (default 1)")
    add_tol(p)
    p.add_argument("--max-iter", type=int, default=30, help="Newton iteration limit (default 30)")
    p.add_argument(
        "--eps",
        type=float,
        default=DEFAULT_EPS,
        help=f"finite-difference step for DP (default {DEFAULT_EPS:g})",
    )
    p.add_argument(
        "--analysis",
        choices=ANALYSES,
        default="full",
        help="fixed point only, with stability (eigenvalues), or full report (default full)",
    )
    add_monodromy(p)
    p.add_argument(
        "--max-speed-mismatch",
        type=float,
        default=None,
        metavar="M_PER_S",
        help="a fixed point is a passive cycle only if xdot comes back to within this, m/s "
        f"(default {DEFAULT_MAX_SPEED_MISMATCH:g}; a body with several feet: its whole section state, "
        f"default {BODY_MAX_MISMATCH:g})",
    )
    p.add_argument(
        "--scan-points",
        type=int,
        default=SCAN_POINTS,
        metavar="N",
        help=f"a body with several feet: how many states (1 to {MAX_SCAN_POINTS}) its scan of the section ranks, "
        "where no --guess is given and the file's stored start is missing or finds no cycle; Newton starts from the "
        f"best {SCAN_CANDIDATES} in turn (default {SCAN_POINTS}; the box: docs' how-to on bodies)",
    )
    add_workers(p, "the scan")
    p.set_defaults(module=__name__)


def _fix(items: list[str], hopper: Hopper) -> dict[str, float]:
    layout, out = hopper.layout, {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            layout.index(name.strip())
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(
                f"--fix {item!r}: expected NAME=VALUE with NAME one of {', '.join(layout.section_names)}"
            ) from None
        if not sep or name.strip() == "xdot":
            raise UsageError(f"--fix {item!r}: expected NAME=VALUE; fix xdot with --speed")
    return out


def settings(args: argparse.Namespace) -> FindGaitSettings | BodyGaitSettings:
    desc = robot_description(args, "utcs")
    if desc.is_body:
        return body_gait.settings(args, desc)
    if args.scan_points != SCAN_POINTS:
        raise UsageError(
            "--scan-points: not for a hopper (its scan is a fixed grid); a body with several feet takes it"
        )
    speed, monodromy = hopper_options(args)
    maps = check_shared(args)
    for name in ("tol", "eps"):
        positive(f"--{name}", getattr(args, name))
    if not 0 < args.rho <= 1:
        raise UsageError(f"--rho: expected 0 < rho <= 1, got {args.rho}")
    if args.max_iter < 0:
        raise UsageError(f"--max-iter: expected a whole number >= 0, got {args.max_iter}")
    if args.max_speed_mismatch is None:
        args.max_speed_mismatch = DEFAULT_MAX_SPEED_MISMATCH
    if not (args.max_speed_mismatch >= 0 and math.isfinite(args.max_speed_mismatch)):
        raise UsageError(f"--max-speed-mismatch: expected a number >= 0 (m/s), got {args.max_speed_mismatch}")
    check_speed(speed)
    count = workers(args.workers)
    hopper = load_hopper(args, "utcs")
    start = guess(args.guess, hopper) if args.guess else None
    return FindGaitSettings(
        hopper, speed, start, tuple(args.free), _fix(args.fix, hopper),
        NewtonOptions(args.rho, args.tol, args.max_iter, args.eps), maps, args.analysis, args.max_speed_mismatch,
        monodromy, count, args.quiet, args.json,
    )  # fmt: skip


def run(s: FindGaitSettings | BodyGaitSettings) -> int:
    if isinstance(s, BodyGaitSettings):
        return body_gait.run(s)
    from hopper_pin.gaits import find_gait
    from hopper_pin.io import gait_result_to_json, write
    from hopper_pin.viz import gait_table

    with pool(s.workers) as executor, progress_bar(s.quiet, "scan") as progress:
        result = find_gait(
            s.hopper, s.speed, guess=s.guess, free=s.free, fix=dict(s.fix), solver=s.solver,
            tolerances=s.maps.tolerances, analysis=s.analysis, max_speed_mismatch=s.max_speed_mismatch,
            monodromy=s.monodromy, backend=s.maps.backend,
            executor=executor, progress=progress,
        )  # fmt: skip
    print(gait_table(result))
    if s.json:
        write(s.json, gait_result_to_json(result))
    return 0 if result.success else 1

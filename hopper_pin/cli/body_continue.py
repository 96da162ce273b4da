"""``hopper continue`` on a body with several feet: its settings (the stored start filling what
the options leave out, as ``find-gait`` has them) and its run."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.cli.common import (
    NoResult,
    UsageError,
    check_max_points,
    check_out,
    check_shared,
    overrides,
    progress_bar,
)
from hopper_pin.errors import InputError

if TYPE_CHECKING:
    from hopper_pin.continuation import BodyBranch
    from hopper_pin.gaits import SearchStart
    from hopper_pin.model import Body


def add_body_options(p: argparse.ArgumentParser, fix_help: str = "hold a section coordinate fixed") -> None:
    """The options of a body's section, stance, symmetry, contact and fixed coordinates
    (``--fix`` is a hopper's too where ``fix_help`` says so)."""
    from hopper_pin.settings import CONTACT_MODELS

    g = p.add_argument_group("bodies with several feet (hopper_pin.load_body)")
    g.add_argument(
        "--section",
        default=None,
        help="apex, touchdown:FOOT or midstance:FOOT (default: the stored start's, else apex)",
    )
    g.add_argument("--stance", default=None, metavar="FEET", help="the feet on the ground at the section")
    g.add_argument("--symmetry", default=None, metavar="A=B", help="the half-stride map and this relabeling")
    g.add_argument(
        "--contact",
        choices=CONTACT_MODELS,
        default=None,
        help="unilateral (default) or bilateral: a body's contact; a hopper's in stabilize and view --stabilized "
        "(a hopper's find-gait, continue and atlas: bilateral, reporting where the ground pulls)",
    )
    g.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE", help=fix_help)


@dataclass(frozen=True)
class BodyContinueSettings:
    """What ``hopper continue`` follows on a body: the robot, the start, the branch problem and
    the steps (``hopper_pin.continuation.continue_branch``'s arguments)."""

    body: Body
    start: SearchStart
    problem: BodyBranch
    direction: str
    options: dict
    out: Path
    quiet: bool


def settings(args: argparse.Namespace, desc) -> BodyContinueSettings:
    from hopper_pin.cli.body_gait import body_search
    from hopper_pin.continuation import BodyBranch
    from hopper_pin.model import body_from_description

    if args.restart or args.switch:
        raise UsageError(
            f"--{'restart' if args.restart else 'switch'}: not available for a body with several feet yet ({desc.source})"
        )
    if not args.param:
        raise UsageError("--param: required (a registry parameter, e.g. ground.slope)")
    maps = check_shared(args, body=True)
    if not (0 < args.ds_min <= args.ds <= args.ds_max and math.isfinite(args.ds_max)):
        raise UsageError(
            f"--ds-min, --ds, --ds-max: expected 0 < ds-min <= ds <= ds-max (in the parameter's unit), got "
            f"{args.ds_min:g}, {args.ds:g}, {args.ds_max:g}"
        )
    check_max_points(args.max_points)
    if not args.lower < args.upper:
        raise UsageError(f"--from, --to: expected from < to, got {args.lower:g}, {args.upper:g}")
    out = check_out(args.out)
    body = body_from_description(desc, overrides(args.set))
    for name in args.param.split(","):
        if name.strip() not in body.values:
            raise UsageError(
                f"--param {name.strip()}: expected registry parameters of {desc.source} (several, comma-separated, "
                f"move together): {', '.join(body.values)}"
            )
    start = body_search(args, body)
    value = body.value(args.param.split(",")[0].strip())
    if isinstance(value, str) or not args.lower <= value <= args.upper:
        raise UsageError(
            f"--from, --to: the start's {args.param} = {value} lies outside [{args.lower:g}, {args.upper:g}]"
        )
    try:
        problem = BodyBranch(body, args.param, start.section, start.mode, start.symmetry, start.fix,
                             contact=args.contact or "unilateral", rtol=maps.rtol, atol=maps.atol,
                             backend=maps.body_backend)  # fmt: skip
    except InputError as exc:
        raise UsageError(str(exc)) from None
    options = {"ds": args.ds, "ds_min": args.ds_min, "ds_max": args.ds_max, "max_points": args.max_points,
               "bounds": (args.lower, args.upper)}  # fmt: skip
    return BodyContinueSettings(body, start, problem, args.direction, options, out, args.quiet)


def run(s: BodyContinueSettings) -> int:
    from hopper_pin.continuation import body_branch_rows, both_ways, continue_branch, label_footfall_changes
    from hopper_pin.gaits import find_body_gait
    from hopper_pin.io import body_branch_to_json, write, write_table
    from hopper_pin.viz import branch_figure, multipliers_figure, save

    st, problem = s.start, s.problem
    gait = find_body_gait(s.body, st.guess, section=st.section, mode=st.mode, fix=st.fix, symmetry=st.symmetry,
                          contact=problem.options["contact"], rtol=problem.options["rtol"],
                          atol=problem.options["atol"], monodromy=False, method=problem.method,
                          backend=problem.options["backend"])  # fmt: skip
    if not gait.success:
        raise NoResult(f"no gait to start from ({gait.message})")
    u0 = problem.start(gait.x)
    with progress_bar(s.quiet, "continue") as progress:
        if s.direction == "both":
            branch = both_ways(problem, u0, progress=progress, **s.options)
        else:
            branch = continue_branch(problem, u0, direction=1.0 if s.direction == "up" else -1.0, progress=progress,
                                     **s.options)  # fmt: skip
    if not branch.points:
        raise NoResult(f"nothing to continue: {branch.message}")
    branch = label_footfall_changes(problem, branch)
    rows = body_branch_rows(problem, branch)
    s.out.mkdir(parents=True, exist_ok=True)
    written = write_table(rows, s.out / "branch")
    written.append(write(s.out / "branch.json", body_branch_to_json(s.body, problem, branch.message, rows)))
    title = f"{s.body.name}: branch in {problem.parameter} ({st.section})"
    height = f"z at the section {st.section}"
    written += save(branch_figure(rows, problem.parameter, title, height), s.out / "branch", ["png", "pdf"])
    written += save(multipliers_figure(rows, problem.parameter, title), s.out / "multipliers", ["png", "pdf"])
    values = [r["value"] for r in rows]
    print(
        f"{s.body.name}: {len(rows)} points, {problem.parameter} from {min(values):.6g} to {max(values):.6g} ({branch.message})"
    )
    for r in rows:
        if r["label"]:
            print(f"  {r['label']:>2} at {problem.parameter} = {r['value']:.10g}: {r['unstable']} multiplier(s) outside "
                  f"the unit circle; {r['gait']} {r['footfalls']}")  # fmt: skip
    open_ = [r["value"] for r in rows if not r["periodic"]]
    if open_:
        print(f"  ** {len(open_)} point(s) do not come back whole (a held coordinate's dropped equation fails: "
              f"no cycles there), from {problem.parameter} = {min(open_):.6g} to {max(open_):.6g} **")  # fmt: skip
    for path in written:
        print(f"wrote {path}")
    return 0

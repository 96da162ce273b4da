"""``hopper plot``: the paper's figures for one or several models, as PNG, PDF or SVG (a body's
with several feet in ``body_plot.py``)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.cli import body_plot, body_view
from hopper_pin.cli.body_plot import BodyPlotSettings
from hopper_pin.cli.common import (
    MapOptions,
    UsageError,
    add_monodromy,
    add_out,
    add_speed,
    check_shared,
    check_speed,
    hopper_options,
    load_hopper,
    overrides,
    passive_cycle,
    robot_description,
    shared_options,
)
from hopper_pin.settings import MODEL_NAMES, SURVIVAL_CAP

if TYPE_CHECKING:
    from hopper_pin.model import Hopper


@dataclass(frozen=True)
class PlotSettings:
    """What ``hopper plot`` draws: the models (loaded), their gait's speed and the formats."""

    hoppers: tuple[Hopper, ...]
    speed: float
    monodromy: str
    open_loop: bool
    out: Path
    formats: tuple[str, ...]
    maps: MapOptions
    quiet: bool


def add_parser(sub) -> None:
    p = sub.add_parser(
        "plot",
        parents=[shared_options(models=False, json_output=False, progress=True)],
        help="a gait's figures (a hopper's: the paper's)",
        description="The paper's figures for one or several models, as PNG and PDF.",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--models",
        nargs="+",
        choices=MODEL_NAMES,
        default=list(MODEL_NAMES),
        help="models (default: all five)",
    )
    src.add_argument(
        "--urdf",
        nargs="+",
        metavar="ARG",
        help="PATH to a .urdf or .urdf.xacro, then xacro arguments key:=value (a hopper, or a body with several feet)",
    )
    add_speed(p, bodies=True)
    add_monodromy(p)
    p.add_argument(
        "--open-loop",
        action="store_true",
        help="phase portraits and energy over the open-loop run from the fixed point until it falls "
        f"(at most {SURVIVAL_CAP} steps) instead of one period",
    )
    add_out(p, "figures", "the figures")
    p.add_argument("--formats", default="png,pdf", help="comma-separated formats (default png,pdf)")
    body_view.add_body_options(p)
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> PlotSettings | BodyPlotSettings:
    from hopper_pin.model import load

    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    if not formats or any(f not in ("png", "pdf", "svg") for f in formats):
        raise UsageError(f"--formats {args.formats!r}: expected a comma-separated list of png, pdf, svg")
    if args.urdf:
        desc = robot_description(args, "utcs")
        if desc.is_body:
            return body_plot.settings(args, desc, formats)
    speed, monodromy = hopper_options(args, ("guess", "fix"))
    maps = check_shared(args)
    check_speed(speed)
    changes = overrides(args.set)
    if args.urdf:
        hoppers = (load_hopper(args, "utcs"),)
    else:
        hoppers = tuple(load(name, overrides=changes) for name in args.models)
    return PlotSettings(
        hoppers, speed, monodromy, args.open_loop, Path(args.out), formats, maps, args.quiet,
    )  # fmt: skip


def run(s: PlotSettings | BodyPlotSettings) -> int:
    if isinstance(s, BodyPlotSettings):
        return body_plot.run(s)
    from hopper_pin.engine import backend
    from hopper_pin.hybrid import simulate
    from hopper_pin.viz import (
        energy_figure,
        grf_figure,
        grf_in_com_frame,
        height_words,
        phase_portraits,
        save,
        trajectories_figure,
    )

    written: list[Path] = []
    grfs = []
    for hopper in s.hoppers:
        name = hopper.name
        result = passive_cycle(hopper, s.speed, s.maps, s.quiet, f"{name} scan", monodromy=s.monodromy)
        if not result.success:
            print(f"{name}: no cycle ({result.message}); no figures")
            continue
        dyn = backend(s.maps.backend)(hopper)
        one = simulate(dyn, result.x, 1, rtol=s.maps.rtol, atol=s.maps.atol, record=True)
        title = name.upper()
        base = s.out / name
        run, run_title = one, title
        if s.open_loop:
            run = simulate(dyn, result.x, SURVIVAL_CAP, rtol=s.maps.rtol, atol=s.maps.atol, record=True)
            run_title = f"{title}, open loop from the fixed point"
        written += save(phase_portraits(run, dyn, run_title), f"{base}_phase", s.formats)
        written += save(energy_figure(run, dyn, run_title), f"{base}_energy", s.formats)
        written += save(trajectories_figure(one, dyn, title), f"{base}_trajectories", s.formats)
        g = grf_in_com_frame(one, dyn)
        grfs.append((f"{title}: VPP {height_words(g.vpp[1])} the CoM", g))
        ahead = f"{abs(g.vpp[0]):.4f} m {'ahead of' if g.vpp[0] >= 0 else 'behind'}"
        what = f"open loop: {run.message}" if s.open_loop else "one period of the cycle"
        print(f"{name}: {what}; virtual pivot point {height_words(g.vpp[1], 4)} and {ahead} the CoM")
    if grfs:
        written += save(grf_figure(grfs), s.out / "grf", s.formats)
    for path in written:
        print(f"wrote {path}")
    return 0 if grfs else 1

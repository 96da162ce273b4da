"""``hopper view``: a gait animated in the browser (Meshcat, on 127.0.0.1) or as an offline HTML
file (a hopper's; a body's with several feet in ``body_view.py``)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli import body_view
from hopper_pin.cli.body_view import BodyViewSettings
from hopper_pin.cli.common import (
    MapOptions,
    NoResult,
    UsageError,
    add_apex,
    add_monodromy,
    add_speed,
    check_shared,
    check_speed,
    hopper_options,
    load_hopper,
    passive_cycle,
    positive,
    read_result,
    robot_description,
    shared_options,
)
from hopper_pin.cli.stabilize import ClosedLoopOptions, add_closed_loop_options, closed_loop_options

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.model import Hopper

MAX_FPS = 240.0
MAX_FRAMES = 50_000
MAX_CYCLES = 200
MAX_HOPS = 1000
"""Hops of a stabilized run that the view shows at most."""
SHOWN_CONTROLLERS = ("lqr", "lqr-within", "mpc")


@dataclass(frozen=True)
class ViewSettings:
    """What ``hopper view`` shows: the robot and a start (None: search the gait), how, and where."""

    hopper: Hopper
    apex: np.ndarray | None
    from_apex: bool
    speed: float
    monodromy: str
    cycles: int
    open_loop: bool
    playback: float
    fps: float
    html: str | None
    loops: int
    wait: float
    stabilized: ClosedLoopOptions | None
    maps: MapOptions
    quiet: bool


def add_parser(sub) -> None:
    p = sub.add_parser(
        "view",
        parents=[shared_options(json_output=False, progress=True)],
        help="animate a gait in the browser (Meshcat) or as an offline HTML file",
        description="Animate a gait in the browser with Meshcat, or write it as an offline HTML file.",
    )
    p.add_argument("--result", metavar="FILE", help="a find-gait --json result to show")
    add_apex(p)
    add_speed(p, bodies=True)
    add_monodromy(p)
    p.add_argument(
        "--cycles",
        type=int,
        default=5,
        help="periods of the gait to show (default 5); with --open-loop, steps to simulate",
    )
    p.add_argument(
        "--open-loop",
        action="store_true",
        help="the open-loop run from the fixed point (an unstable gait diverges and falls) instead of the periodic orbit",
    )
    p.add_argument(
        "--playback", type=float, default=1.0, help="playback rate, < 1 for slow motion (default 1)"
    )
    p.add_argument(
        "--fps",
        type=float,
        default=30.0,
        help=f"animation frames per second (default 30, at most {MAX_FPS:g})",
    )
    p.add_argument("--html", metavar="FILE", help="write a self-contained HTML animation to FILE and exit")
    p.add_argument(
        "--loops",
        type=int,
        default=3,
        help="times to play the cycles in the browser before exiting (default 3)",
    )
    p.add_argument(
        "--wait", type=float, default=3.0, help="seconds to wait after printing the URL (default 3)"
    )
    p.add_argument(
        "--stabilized",
        action="store_true",
        help="show a run under step-to-step feedback (the default inputs) over the ground of the options below",
    )
    add_closed_loop_options(p, SHOWN_CONTROLLERS)
    body_view.add_body_options(p)
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> ViewSettings | BodyViewSettings:
    for name in ("playback", "fps"):
        positive(f"--{name}", getattr(args, name))
    if args.fps > MAX_FPS:
        raise UsageError(f"--fps: expected at most {MAX_FPS:g} frames per second, got {args.fps:g}")
    if not 1 <= args.cycles <= MAX_CYCLES or not 1 <= args.loops <= 1000 or not 0 <= args.wait <= 3600:
        raise UsageError(
            f"--cycles: expected 1..{MAX_CYCLES}, --loops 1..1000, --wait 0..3600 s; "
            f"got {args.cycles}, {args.loops}, {args.wait:g}"
        )
    if args.result and not (args.urdf or args.model):
        desc = body_view.result_robot(args)
        if desc is not None:
            return body_view.settings(args, desc, MAX_FRAMES)
    desc = robot_description(args, "utcs")
    if desc.is_body:
        return body_view.settings(args, desc, MAX_FRAMES)
    speed, monodromy = hopper_options(args, ("guess", "fix"), allow=("contact",) if args.stabilized else ())
    maps = check_shared(args)
    check_speed(speed)
    stabilized = None
    if args.stabilized:
        stabilized = closed_loop_options(args, MAX_HOPS)
    apex = None
    if args.result:
        hopper = load_hopper(args, "utcs") if (args.urdf or args.model) else None
        apex, hopper = read_result(args.result, "--result", hopper)
    else:
        hopper = load_hopper(args, "utcs")
        if args.apex:
            apex = hopper.layout.parse(args.apex)
    return ViewSettings(
        hopper, apex, bool(args.apex), speed, monodromy, args.cycles, args.open_loop,
        args.playback, args.fps, args.html, args.loops, args.wait, stabilized, maps,
        args.quiet,
    )  # fmt: skip


def run(s: ViewSettings | BodyViewSettings) -> int:
    if isinstance(s, BodyViewSettings):
        return body_view.run(s)
    from hopper_pin.engine import backend
    from hopper_pin.hybrid import simulate
    from hopper_pin.viz import frames_from, repeat_period, repeat_trace, stabilized_frames

    apex = s.apex
    if apex is None:
        found = passive_cycle(s.hopper, s.speed, s.maps, s.quiet, "scan", monodromy=s.monodromy)
        if not found.success:
            raise NoResult(f"no gait found for {s.hopper.name} ({found.message}); give --apex or --result")
        apex = found.x
    if s.stabilized is not None:
        c = s.stabilized
        shown = stabilized_frames(
            s.hopper,
            apex,
            c.controller,
            c.hops,
            c.ground_noise,
            c.step_down,
            c.seed,
            s.fps,
            s.playback,
            s.maps.backend,
            c.conditions(),
        )
        if shown is None:
            raise NoResult("nothing to show: the stabilized run recorded no hop")
        if len(shown.frames.t) > MAX_FRAMES:
            raise UsageError(f"--hops {c.hops}: more than {MAX_FRAMES} frames; lower --fps or --hops")
        print(f"{shown.message}; {len(shown.frames.t)} frames")
        return _show(s, shown.frames, shown.trace, shown.ground)
    dyn = backend(s.maps.backend)(s.hopper)
    open_loop = s.open_loop or s.from_apex
    sim = simulate(dyn, apex, s.cycles if open_loop else 1, rtol=s.maps.rtol, atol=s.maps.atol, record=True)
    if len(sim.trajectory.t) < 2 or (not open_loop and not sim.success):
        raise NoResult(f"nothing to show: {sim.message}")
    duration = sim.trajectory.t[-1] * (1 if open_loop else s.cycles)
    if duration * s.fps / s.playback > MAX_FRAMES:
        raise UsageError(
            f"--fps {s.fps:g} --playback {s.playback:g}: {duration:.3g} s of gait would take more than "
            f"{MAX_FRAMES} frames; lower --fps or --cycles, or raise --playback"
        )
    frames = frames_from(sim, dyn, s.fps, s.playback)
    trace = sim.trajectory.y[:, :2]
    if open_loop:
        what = "open loop from --apex" if s.from_apex else "open loop from the fixed point"
        print(f"{s.hopper.name}: {what}: {sim.message}; {len(frames.t)} frames")
    else:
        step = sim.steps[0]
        stride = float(step.apex.after[0] - sim.trajectory.y[0, 0])
        frames = repeat_period(frames, s.cycles, step.period, stride)
        trace = repeat_trace(trace, s.cycles, stride)
        print(
            f"{s.hopper.name}: the periodic orbit, one period ({step.period:.4f} s, stride {stride:.4f} m) "
            f"shown {s.cycles} time(s); {len(frames.t)} frames (--open-loop shows the fall)"
        )
    return _show(s, frames, trace)


def _show(s: ViewSettings, frames, trace: np.ndarray, ground=None) -> int:
    """Serve the frames in Meshcat (127.0.0.1) or write them as an offline HTML page."""
    import signal
    import time

    from hopper_pin.viz import HopperScene, MeshcatServer, write_html

    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    with MeshcatServer() as server:
        scene = HopperScene(s.hopper, server.visualizer(), com_trace=trace, ground=ground)
        if s.html:
            path = write_html(scene, frames, s.fps, s.html)
            print(f"wrote {path} (open it in a browser; no server needed)")
            return 0
        scene.show(frames.y[0], frames.grf[0], frames.contact[0])
        print(f"open {server.web_url} in a browser (serving on 127.0.0.1 only; Ctrl-C ends)", flush=True)
        time.sleep(s.wait)
        scene.play(frames, s.fps, s.loops)
    print("done; Meshcat server stopped")
    return 0

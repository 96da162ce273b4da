"""``hopper view`` on a body with several feet: its settings (the search's are find-gait's,
``body_gait.py``), the gait found and recorded, and its run (Meshcat on 127.0.0.1, or one
offline HTML page written without a server).

Also what ``hopper view`` and ``hopper plot`` share for bodies: the options of the body's search
(:func:`add_body_options`), their refusal for a hopper, and the recorded gait
(:func:`recorded_gait`)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli import body_continue, body_gait
from hopper_pin.cli.body_gait import BodyGaitSettings
from hopper_pin.cli.common import NoResult, UsageError

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.gaits import BodyGait
    from hopper_pin.hybrid import Stride
    from hopper_pin.maps import StrideMap
    from hopper_pin.model import Body

HOPPER_ONLY = {"result": "--result", "apex": "--apex", "stabilized": "--stabilized"}
"""Options of the hopper's view that a body has not (yet): the option's attribute -> its name."""


@dataclass(frozen=True)
class BodyViewSettings:
    """What ``hopper view`` shows of a body: the search for its gait (find-gait's settings), how
    many strides, the periodic orbit or the open-loop walk, and how and where it is shown."""

    search: BodyGaitSettings
    cycles: int
    open_loop: bool
    playback: float
    fps: float
    html: str | None
    loops: int
    wait: float
    max_frames: int
    quiet: bool


def add_body_options(p: argparse.ArgumentParser) -> None:
    """The options of a body's search: continue's group (the section, its stance, the symmetry,
    the contact model, the coordinates held fixed) and the start."""
    body_continue.add_body_options(
        p, fix_help="also hold a section coordinate at a value (e.g. z=1.0); xdot is --speed"
    )
    p.add_argument(
        "--guess", default=None, metavar="STATE",
        help="a body's search start on the section, comma-separated in its order (default: the file's stored start)",
    )  # fmt: skip


def search_settings(args: argparse.Namespace, desc) -> BodyGaitSettings:
    """The body's search as find-gait makes it (``body_gait.settings``), with find-gait's
    defaults for the options this command has not, the fixed point only (no multipliers)."""
    defaults = _find_gait_defaults()
    merged = vars(defaults) | {k: v for k, v in vars(args).items() if k in vars(defaults)}
    merged.update(analysis="fixed_point", json=None)
    return body_gait.settings(argparse.Namespace(**merged), desc)


def _find_gait_defaults() -> argparse.Namespace:
    """Every option of ``hopper find-gait`` at its default (its parser's own)."""
    from hopper_pin.cli import find_gait
    from hopper_pin.cli.common import Parser

    root = Parser(add_help=False)
    find_gait.add_parser(root.add_subparsers(dest="command", parser_class=Parser))
    return root.parse_args(["find-gait"])


def result_robot(args: argparse.Namespace):
    """The robot of ``--result`` where it is a body's gait (None: a hopper's result): the file's
    embedded robot, whose overrides and found parameters become ``--set`` and the result
    ``--guess`` (the view then starts from the result's fixed point, of the result's body)."""
    from hopper_pin.io import body_start_from_json, read_json

    data = read_json(args.result, "--result")
    kind = data.get("kind")
    if kind in ("body_branch", "body_stabilized"):
        raise UsageError(
            f"--result {args.result}: a body's {kind.split('_')[1]} file; view shows a gait: give a find-gait --json result"
        )
    if kind != "body_gait":
        return None
    own, _ = body_start_from_json(data, f"--result {args.result}")
    found = data.get("parameters") or {}
    args.set = [
        *(f"{k}={v}" for k, v in own.overrides),
        *(f"{k}={float(v)!r}" for k, v in found.items()),
        *args.set,
    ]
    args.guess, args.result = args.result, None
    return own.description


def settings(args: argparse.Namespace, desc, max_frames: int) -> BodyViewSettings:
    """The body's view from the options (``view.settings`` has checked the playback's)."""
    for attr, option in HOPPER_ONLY.items():
        if getattr(args, attr, None):
            raise UsageError(
                f"{option}: not for a body with several feet yet ({desc.source}): the view finds the body's gait; "
                "start it from a find-gait result with --guess FILE.json"
            )
    search = search_settings(args, desc)
    return BodyViewSettings(search, args.cycles, args.open_loop, args.playback, args.fps, args.html, args.loops,
                            args.wait, max_frames, args.quiet)  # fmt: skip


def recorded_gait(s: BodyGaitSettings) -> tuple[BodyGait, Body, StrideMap, Stride]:
    """The gait of ``s`` (find-gait's search, its scan included, fixed point only), its body (with a free
    parameter's value), its map recording, and the map's period from the fixed point, recorded
    (``Stride.pieces``). NoResult where no periodic gait is found."""
    from hopper_pin.hybrid import Section, Symmetry
    from hopper_pin.maps import BodySection, StrideMap

    gait = body_gait.gait(s, monodromy=False)
    if not gait.success or not gait.closure <= s.max_mismatch:
        why = gait.message if not gait.success else f"the state comes back to within {gait.closure:.3g} only"
        raise NoResult(f"no gait found for {s.body.name} ({why}); give --guess")
    body = s.body.with_parameters(gait.parameters) if gait.parameters else s.body
    sym = Symmetry.parse(gait.symmetry, body) if gait.symmetry else None
    section = BodySection(body, Section.parse(gait.section, body), frozenset(gait.mode))
    P = StrideMap(
        section, symmetry=sym, contact=gait.contact, rtol=s.rtol, atol=s.atol, record=True, backend=s.backend
    )
    stride = P.stride(gait.x)
    if stride.fall is not None:
        raise NoResult(f"nothing to show: the recorded stride of {body.name} fell ({stride.fall.message})")
    return gait, body, P, stride


def run(s: BodyViewSettings) -> int:
    from hopper_pin.viz import BodyMotion

    gait, body, P, stride = recorded_gait(s.search)
    halves = 2 if P.symmetry is not None else 1
    period = stride.period * halves
    if period * s.cycles * s.fps / s.playback > s.max_frames:
        raise UsageError(
            f"--fps {s.fps:g} --playback {s.playback:g}: {period * s.cycles:.3g} s of gait would take more than "
            f"{s.max_frames} frames; lower --fps or --cycles, or raise --playback"
        )
    name = f"{body.name}: {gait.gait_name}"
    if s.open_loop:
        motion = BodyMotion.open_loop(body, P.walk, stride, s.cycles)
        done = (len(motion.segments) + halves - 1) // halves
        end = "" if motion.fall is None else f"; fell in stride {done}: {motion.fall.reason}"
        what = f"open loop from the fixed point, {done} stride(s){end}"
    else:
        motion = BodyMotion.periodic(body, stride, P.symmetry, s.cycles)
        advance = float(stride.y1[0] - stride.y0[0]) * halves
        what = (
            f"the periodic orbit, one stride ({period:.4f} s, {advance:.4f} m"
            f"{', two relabeled half strides' if halves == 2 else ''}) shown {s.cycles} time(s)"
        )
    frames = motion.frames(s.fps, s.playback)
    if len(frames.t) < 2:
        raise NoResult(f"nothing to show: {name}: fewer than two frames")
    print(f"{name}: {what}; {len(frames.t)} frames", flush=True)
    trace = motion.dense(rate=max(60.0, 2 * s.fps / s.playback), per_piece=2).y[:, :2]
    return _show(s, body, frames, trace)


def _show(s: BodyViewSettings, body: Body, frames, trace: np.ndarray) -> int:
    """Write the offline page (no server), or serve the frames in Meshcat (127.0.0.1)."""
    import signal
    import time

    from hopper_pin.viz import BodyScene, MeshcatServer, write_body_html

    if s.html:
        path = write_body_html(body, frames, s.fps, s.html, trace)
        print(f"wrote {path} (open it in a browser; no server needed)")
        return 0
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    with MeshcatServer() as server:
        scene = BodyScene(body, server.visualizer(), frames, trace)
        scene.show(frames, 0)
        print(f"open {server.web_url} in a browser (serving on 127.0.0.1 only; Ctrl-C ends)", flush=True)
        time.sleep(s.wait)
        scene.play(frames, s.fps, s.loops)
    print("done; Meshcat server stopped")
    return 0

"""The ``hopper`` command: ``simulate``, ``find-gait``, ``view``, ``plot``, ``continue``, ``atlas``,
``stabilize``.

``hopper-simulate``, ``hopper-find-gait``, ``hopper-view`` and ``hopper-plot`` are aliases.
The commands own the process pools and the progress bars; the library is silent and serial.

Exit status: 0 success, 1 no result (a fall, no fixed point), 2 bad arguments, robot or result
file, or an OSError (a file, a server that does not start; one line on stderr), 3 an internal error (one line; ``--debug`` shows the traceback),
130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.engine.compiled import backend_name, unavailable
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.model.hopper import Hopper, load
from hopper_pin.processes import pool_worker
from hopper_pin.settings import (
    BACKEND_ENVIRONMENT,
    BACKENDS,
    DEFAULT_ATOL,
    DEFAULT_EPS,
    DEFAULT_RTOL,
    DEFAULT_SPEED,
    MODEL_NAMES,
)

MAX_FPS = 240.0
MAX_FRAMES = 50_000
MAX_CYCLES = 200


class UsageError(Exception):
    """Bad command-line input; printed as one line, exit status 2."""


class NoResult(Exception):
    """The run worked but found nothing to report (no gait); printed as one line, exit status 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + message
        raise UsageError(message)


# ---------------------------------------------------------------- shared options


def _common(models: bool = True, json_output: bool = True, progress: bool = False) -> _Parser:
    """The options every subcommand shares, bound to the library's defaults."""
    p = _Parser(add_help=False)
    if models:
        src = p.add_mutually_exclusive_group()
        src.add_argument("--model", choices=MODEL_NAMES, help="bundled model")
        src.add_argument(
            "--urdf",
            nargs="+",
            metavar="ARG",
            help="PATH to a .urdf or .urdf.xacro, then xacro arguments key:=value",
        )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a parameter by registry name (e.g. hip.stiffness=12, trunk.mass=10, foot.radius=0.05)",
    )
    p.add_argument(
        "--rtol",
        type=float,
        default=DEFAULT_RTOL,
        help=f"integrator relative tolerance (default {DEFAULT_RTOL:g})",
    )
    p.add_argument(
        "--atol",
        type=float,
        default=DEFAULT_ATOL,
        help=f"integrator absolute tolerance (default {DEFAULT_ATOL:g})",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="return maps on the compiled core, on the core with generated code (CasADi, the casadi "
        "extra; built once and cached) or on the Python reference path (default: "
        f"${BACKEND_ENVIRONMENT}, else auto: compiled where it is installed)",
    )
    if json_output:
        p.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE")
    if progress:
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    return p


def _monodromy_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--monodromy",
        choices=("variational", "fd"),
        default="variational",
        help="how Newton's Jacobian and DP are computed: the variational equations with saltation "
        "matrices (exact, default) or central differences",
    )


def _speed_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--speed",
        type=float,
        default=DEFAULT_SPEED,
        help=f"forward speed xdot at apex, m/s (default {DEFAULT_SPEED:g})",
    )


def _workers_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="processes for the scan (default: up to 2; at most the machine's cores)",
    )


def _overrides(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(
                f"--set {item!r}: expected NAME=VALUE with NAME a parameter (e.g. hip.stiffness)"
            )
        out[name.strip()] = value.strip()
    return out


def _load(args: argparse.Namespace, default_model: str) -> Hopper:
    overrides = _overrides(args.set)
    if args.urdf:
        return load(args.urdf[0], overrides=overrides, xacro_args=args.urdf[1:])
    return load(args.model or default_model, overrides=overrides)


def _positive(name: str, value: float) -> None:
    if not (value > 0 and np.isfinite(value)):
        raise UsageError(f"{name}: expected a positive number, got {value}")


def _check_common(args: argparse.Namespace) -> None:
    from hopper_pin.settings import check_tolerances

    check_tolerances(args.rtol, args.atol, ("--rtol", "--atol"))
    if getattr(args, "json", None):
        from hopper_pin.io.results import check_writable

        check_writable(args.json, "--json")


def _check_speed(speed: float) -> None:
    from hopper_pin.settings import MAX_SPEED

    if not abs(speed) <= MAX_SPEED:
        raise UsageError(
            f"--speed: expected a forward speed of at most {MAX_SPEED:g} m/s in size, got {speed:g}"
        )


def _workers(requested: int | None, default: int = 2) -> tuple[int, str]:
    """Worker processes for ``--workers`` (``default`` if not given), capped at the machine's
    cores, and a note if capped."""
    cores = os.cpu_count() or 1
    if requested is None:
        return min(cores, default), ""
    if requested < 1:
        raise UsageError(f"--workers: expected a whole number >= 1, got {requested}")
    if requested > cores:
        return cores, f"note: --workers {requested} capped at the {cores} cores of this machine"
    return requested, ""


@contextmanager
def _pool(workers: int) -> Iterator[Executor | None]:
    """A process pool for ``workers > 1`` (None otherwise); on Ctrl-C (or any error) the workers
    (which ignore SIGINT) are ended at once, not at the end of their current task (an atlas slice
    can take minutes), and with them the queued work; they end with this process too."""
    if workers <= 1:
        yield None
        return
    pool = ProcessPoolExecutor(workers, initializer=pool_worker)
    try:
        yield pool
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        # With its workers ended the pool's thread fails the queued work (BrokenProcessPool) and
        # ends at once; waiting for it here leaves nothing for the interpreter's exit to join.
        pool.shutdown(wait=True)
        raise
    pool.shutdown()


@contextmanager
def _bar(quiet: bool, desc: str, unit: str = "it") -> Iterator[Callable[..., None] | None]:
    """A tqdm progress bar on stderr as a ``progress(done, total, **counts)`` callback (None if
    quiet); ``counts`` (e.g. ``cycles=3``) are shown beside the bar."""
    if quiet:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(desc=desc, unit=unit, leave=False, disable=None)
    try:

        def update(done: int, total: int, **counts: int) -> None:
            bar.total = total
            bar.n = done
            if counts:
                bar.set_postfix(counts, refresh=False)
            bar.refresh()

        yield update
    finally:
        bar.close()


def _fmt(values: Sequence[float], width: int = 11, prec: int = 5) -> str:
    return " ".join(f"{v:>{width}.{prec}g}" for v in values)


# ---------------------------------------------------------------- hopper simulate


def _simulate_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        parents=[_common()],
        help="simulate from an apex state",
        description="Simulate the hybrid dynamics from an apex state and print each apex reached.",
    )
    p.add_argument(
        "--apex", help="apex state, e.g. z,theta,phi,xdot,thetadot,phidot (default: the stored guess)"
    )
    p.add_argument("--steps", type=int, default=5, help="number of apex-to-apex steps (default 5)")
    p.set_defaults(run=_simulate, default_model="chls")


def _simulate(args: argparse.Namespace) -> int:
    from hopper_pin.engine.compiled import backend as default_backend
    from hopper_pin.gaits.analysis import apex_energy
    from hopper_pin.hybrid.simulation import simulate
    from hopper_pin.io.results import simulation_to_json, write

    if args.steps < 1:
        raise UsageError(f"--steps: expected a whole number >= 1, got {args.steps}")
    _check_common(args)
    hopper = _load(args, args.default_model)
    if args.apex is not None:
        apex = hopper.layout.parse(args.apex)
    elif hopper.guess is not None:
        apex = hopper.guess
    else:
        raise UsageError(f"--apex: required, {hopper.source} stores no guess")
    if args.dry_run:
        return 0
    dyn = default_backend()(hopper)
    sim = simulate(dyn, apex, args.steps, rtol=args.rtol, atol=args.atol)
    print(f"model {hopper.name} ({hopper.source}); rtol {args.rtol:g}, atol {args.atol:g}")
    names = hopper.layout.section_names
    print(f"{'apex':>5} " + " ".join(f"{n:>11}" for n in names) + f" {'energy J':>12}")
    for i, a in enumerate(sim.apexes):
        print(f"{i:>5} " + _fmt(a) + f" {apex_energy(dyn, a):>12.6f}")
    print(
        f"{'step':>5} {'impact J':>12} {'liftoff J':>12} {'apex dE J':>12} {'stance s':>10} {'flight s':>10}"
    )
    for i, s in enumerate(sim.steps, 1):
        d_e = s.apex.energy_after - apex_energy(dyn, s.apex_before)
        print(
            f"{i:>5} {s.impact_loss:>12.4e} {s.liftoff_loss:>12.4e} {d_e:>12.4e} {s.stance_time:>10.5f} {s.flight_time:>10.5f}"
        )
    print(sim.message)
    if args.json:
        settings = {"rtol": args.rtol, "atol": args.atol, "steps": args.steps}
        write(args.json, simulation_to_json(sim, hopper, settings))
    return 0 if sim.success else 1


# ---------------------------------------------------------------- hopper find-gait


def _find_gait_parser(sub) -> None:
    from hopper_pin.settings import ANALYSES, DEFAULT_MAX_SPEED_MISMATCH

    p = sub.add_parser(
        "find-gait",
        parents=[_common(progress=True)],
        help="find a passive limit cycle",
        description="Find a passive limit cycle by Newton's method on the apex Poincare map.",
    )
    _speed_option(p)
    p.add_argument(
        "--guess",
        help="initial apex state z,theta,phi,xdot,thetadot,phidot, or a --json result FILE (xdot is set to --speed)",
    )
    p.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="also hold an apex coordinate fixed (z, theta, phi, thetadot, phidot); xdot is --speed",
    )
    p.add_argument(
        "--free",
        action="append",
        default=[],
        metavar="PARAM",
        help="add a parameter to the unknowns (e.g. hip.stiffness)",
    )
    p.add_argument("--rho", type=float, default=1.0, help="Newton relaxation 0 < rho <= 1 (default 1)")
    p.add_argument(
        "--tol", type=float, default=1e-10, help="residual tolerance on the free coordinates (default 1e-10)"
    )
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
    _monodromy_option(p)
    p.add_argument(
        "--max-speed-mismatch",
        type=float,
        default=DEFAULT_MAX_SPEED_MISMATCH,
        metavar="M_PER_S",
        help="a fixed point is a passive cycle only if xdot comes back to within this, m/s "
        f"(default {DEFAULT_MAX_SPEED_MISMATCH:g})",
    )
    _workers_option(p)
    p.set_defaults(run=_find_gait, default_model="utcs")


def _guess(text: str, hopper: Hopper) -> np.ndarray:
    """``--guess``: a result file (anything that names a file or ends in .json) or a state."""
    if Path(text).is_file() or text.endswith(".json") or os.sep in text:
        return _read_result(text, "--guess", hopper)[0]
    return hopper.layout.parse(text, "--guess")


def _find_gait(args: argparse.Namespace) -> int:
    from hopper_pin.gaits.find import find_gait
    from hopper_pin.io.results import gait_result_to_json, write
    from hopper_pin.viz.report import gait_table

    _check_common(args)
    for name in ("tol", "eps"):
        _positive(f"--{name}", getattr(args, name))
    if not 0 < args.rho <= 1:
        raise UsageError(f"--rho: expected 0 < rho <= 1, got {args.rho}")
    if args.max_iter < 0:
        raise UsageError(f"--max-iter: expected a whole number >= 0, got {args.max_iter}")
    if not (args.max_speed_mismatch >= 0 and np.isfinite(args.max_speed_mismatch)):
        raise UsageError(f"--max-speed-mismatch: expected a number >= 0 (m/s), got {args.max_speed_mismatch}")
    _check_speed(args.speed)
    workers, note = _workers(args.workers)
    hopper = _load(args, args.default_model)
    layout = hopper.layout
    guess = _guess(args.guess, hopper) if args.guess else None
    fix = {}
    for item in args.fix:
        name, sep, value = item.partition("=")
        try:
            layout.index(name.strip())
            fix[name.strip()] = float(value)
        except ValueError:
            raise UsageError(
                f"--fix {item!r}: expected NAME=VALUE with NAME one of {', '.join(layout.section_names)}"
            ) from None
        if not sep or name.strip() == "xdot":
            raise UsageError(f"--fix {item!r}: expected NAME=VALUE; fix xdot with --speed")
    if args.dry_run:
        return 0
    if note:
        print(note, file=sys.stderr)
    with _pool(workers) as pool, _bar(args.quiet, "scan") as progress:
        result = find_gait(
            hopper,
            args.speed,
            guess=guess,
            free=tuple(args.free),
            fix=fix,
            rho=args.rho,
            tol=args.tol,
            max_iter=args.max_iter,
            eps=args.eps,
            rtol=args.rtol,
            atol=args.atol,
            analysis=args.analysis,
            max_speed_mismatch=args.max_speed_mismatch,
            monodromy=args.monodromy,
            executor=pool,
            progress=progress,
        )
    print(gait_table(result))
    if args.json:
        write(args.json, gait_result_to_json(result))
    return 0 if result.success else 1


# ---------------------------------------------------------------- hopper view


def _view_parser(sub) -> None:
    p = sub.add_parser(
        "view",
        parents=[_common(json_output=False, progress=True)],
        help="animate a gait in the browser (Meshcat) or as an offline HTML file",
        description="Animate a gait in the browser with Meshcat, or write it as an offline HTML file.",
    )
    p.add_argument("--result", metavar="FILE", help="a find-gait --json result to show")
    p.add_argument("--apex", help="simulate from this apex state z,theta,phi,xdot,thetadot,phidot")
    _speed_option(p)
    _monodromy_option(p)
    p.add_argument(
        "--cycles",
        type=int,
        default=5,
        help="periods of the gait to show (default 5); with --open-loop, steps to simulate",
    )
    p.add_argument(
        "--open-loop",
        action="store_true",
        help="show the open-loop simulation from the fixed point (the unstable gait diverges and falls) "
        "instead of the periodic orbit",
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
    from hopper_pin.cli.stabilize import add_view_options

    add_view_options(p)
    p.set_defaults(run=_view, default_model="utcs")


def _read_result(path: str, option: str, hopper: Hopper | None = None) -> tuple[np.ndarray, Hopper]:
    """A find-gait --json file: its best apex state and the hopper it describes, rebuilt from the
    robot description embedded in the file (plain URDF and its hash; no xacro, no other file is
    read) with the free parameters of that fixed point, unless ``hopper`` is given."""
    from hopper_pin.io.results import gait_result_from_json, read_json
    from hopper_pin.model.spec import HopperSpec

    data = read_json(path, option)
    try:
        if hopper is None:
            fp = data["fixed_points"][0]
            spec = HopperSpec.from_json(data["robot"]).with_overrides(fp.get("free_parameters", {}))
            hopper = spec.load()
        result = gait_result_from_json(data, hopper)
    except (HopperModelError, InputError) as exc:
        raise InputError(f"{option} {path}: {exc}") from None
    except (KeyError, IndexError, TypeError, AttributeError, ValueError) as exc:
        raise InputError(
            f"{option} {path}: not a find-gait --json result with a fixed point ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    if result.x is None:
        raise InputError(f"{option} {path}: the result holds no fixed point")
    return result.x, hopper


def _cycle(hopper: Hopper, args: argparse.Namespace, desc: str, guess: np.ndarray | None = None):
    """The passive cycle at ``--speed`` (fixed point only) that view, plot and continue start from."""
    from hopper_pin.gaits.find import find_gait

    with _bar(args.quiet, desc) as progress:
        return find_gait(
            hopper,
            args.speed,
            guess=guess,
            rtol=args.rtol,
            atol=args.atol,
            analysis="fixed_point",
            monodromy=getattr(args, "monodromy", "variational"),
            progress=progress,
        )


def _gait_source(args: argparse.Namespace) -> tuple[Hopper, np.ndarray]:
    """The hopper and apex state to show: ``--result FILE``, ``--apex STATE`` or a new search."""
    if args.result:
        hopper = _load(args, args.default_model) if (args.urdf or args.model) else None
        apex, hopper = _read_result(args.result, "--result", hopper)
        return hopper, apex
    hopper = _load(args, args.default_model)
    if args.apex:
        return hopper, hopper.layout.parse(args.apex)
    if args.dry_run:
        return hopper, None
    result = _cycle(hopper, args, "scan")
    if not result.success:
        raise NoResult(f"no gait found for {hopper.name} ({result.message}); give --apex or --result")
    return hopper, result.x


def _view(args: argparse.Namespace) -> int:

    from hopper_pin.dynamics.terms import PinocchioDynamics
    from hopper_pin.hybrid.simulation import simulate
    from hopper_pin.viz.scene import frames_from, repeat_period, repeat_trace

    for name in ("playback", "fps"):
        _positive(f"--{name}", getattr(args, name))
    if args.fps > MAX_FPS:
        raise UsageError(f"--fps: expected at most {MAX_FPS:g} frames per second, got {args.fps:g}")
    if not 1 <= args.cycles <= MAX_CYCLES or not 1 <= args.loops <= 1000 or not 0 <= args.wait <= 3600:
        raise UsageError(
            f"--cycles: expected 1..{MAX_CYCLES}, --loops 1..1000, --wait 0..3600 s; "
            f"got {args.cycles}, {args.loops}, {args.wait:g}"
        )
    _check_common(args)
    _check_speed(args.speed)
    hopper, apex = _gait_source(args)
    if args.dry_run:
        return 0
    dyn = PinocchioDynamics(hopper)
    ground = None
    if args.stabilized:
        from hopper_pin.cli.stabilize import stabilized_frames

        frames, trace, ground, what = stabilized_frames(hopper, apex, args)
        if len(frames.t) > MAX_FRAMES:
            raise UsageError(f"--hops {args.hops}: more than {MAX_FRAMES} frames; lower --fps or --hops")
        print(f"{what}; {len(frames.t)} frames")
        return _show(hopper, frames, trace, args, ground)
    open_loop = args.open_loop or bool(args.apex)
    steps = args.cycles if open_loop else 1
    sim = simulate(dyn, apex, steps, rtol=args.rtol, atol=args.atol, record=True)
    if len(sim.trajectory.t) < 2 or (not open_loop and not sim.success):
        raise NoResult(f"nothing to show: {sim.message}")
    duration = sim.trajectory.t[-1] * (1 if open_loop else args.cycles)
    if duration * args.fps / args.playback > MAX_FRAMES:
        raise UsageError(
            f"--fps {args.fps:g} --playback {args.playback:g}: {duration:.3g} s of gait would take more than "
            f"{MAX_FRAMES} frames; lower --fps or --cycles, or raise --playback"
        )
    frames = frames_from(sim, dyn, args.fps, args.playback)
    trace = sim.trajectory.y[:, :2]
    if open_loop:
        what = "open loop from --apex" if args.apex else "open loop from the fixed point"
        print(f"{hopper.name}: {what}: {sim.message}; {len(frames.t)} frames")
    else:
        step = sim.steps[0]
        stride = float(step.apex.after[0] - sim.trajectory.y[0, 0])
        frames = repeat_period(frames, args.cycles, step.period, stride)
        trace = repeat_trace(trace, args.cycles, stride)
        print(
            f"{hopper.name}: the periodic orbit, one period ({step.period:.4f} s, stride {stride:.4f} m) "
            f"shown {args.cycles} time(s); {len(frames.t)} frames (--open-loop shows the fall)"
        )
    return _show(hopper, frames, trace, args)


def _show(hopper: Hopper, frames, trace: np.ndarray, args: argparse.Namespace, ground=None) -> int:
    """Serve the frames in Meshcat (127.0.0.1) or write them as an offline HTML page."""
    import time

    from hopper_pin.viz.scene import HopperScene, MeshcatServer, write_html

    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    with MeshcatServer() as server:
        scene = HopperScene(hopper, server.visualizer(), com_trace=trace, ground=ground)
        if args.html:
            path = write_html(scene, frames, args.fps, args.html)
            print(f"wrote {path} (open it in a browser; no server needed)")
            return 0
        scene.show(frames.y[0], frames.grf[0], frames.contact[0])
        print(f"open {server.web_url} in a browser (serving on 127.0.0.1 only; Ctrl-C ends)", flush=True)
        time.sleep(args.wait)
        scene.play(frames, args.fps, args.loops)
    print("done; Meshcat server stopped")
    return 0


# ---------------------------------------------------------------- hopper plot


def _plot_parser(sub) -> None:
    p = sub.add_parser(
        "plot",
        parents=[_common(models=False, json_output=False, progress=True)],
        help="the paper's figures",
        description="The paper's figures for one or several models, as PNG and PDF.",
    )
    p.add_argument(
        "--models",
        nargs="+",
        choices=MODEL_NAMES,
        default=list(MODEL_NAMES),
        help="models (default: all five)",
    )
    _speed_option(p)
    _monodromy_option(p)
    p.add_argument(
        "--open-loop",
        action="store_true",
        help="phase portraits and energy over the open-loop run from the fixed point until it falls "
        f"(at most {50} steps) instead of one period",
    )
    p.add_argument("--out", default="figures", help="output folder (default ./figures)")
    p.add_argument("--formats", default="png,pdf", help="comma-separated formats (default png,pdf)")
    p.set_defaults(run=_plot)


def _plot(args: argparse.Namespace) -> int:
    from hopper_pin.dynamics.terms import PinocchioDynamics
    from hopper_pin.hybrid.simulation import simulate
    from hopper_pin.settings import SURVIVAL_CAP
    from hopper_pin.viz.plots import (
        energy_figure,
        grf_figure,
        grf_in_com_frame,
        height_words,
        phase_portraits,
        save,
        trajectories_figure,
    )

    _check_common(args)
    _check_speed(args.speed)
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    if not formats or any(f not in ("png", "pdf", "svg") for f in formats):
        raise UsageError(f"--formats {args.formats!r}: expected a comma-separated list of png, pdf, svg")
    overrides = _overrides(args.set)
    if args.dry_run:
        for name in args.models:
            load(name, overrides=overrides)
        return 0
    written: list[Path] = []
    grfs = []
    for name in args.models:
        hopper = load(name, overrides=overrides)
        result = _cycle(hopper, args, f"{name} scan")
        if not result.success:
            print(f"{name}: no cycle ({result.message}); no figures")
            continue
        dyn = PinocchioDynamics(hopper)
        one = simulate(dyn, result.x, 1, rtol=args.rtol, atol=args.atol, record=True)
        title = name.upper()
        base = Path(args.out) / name
        run, run_title = one, title
        if args.open_loop:
            run = simulate(dyn, result.x, SURVIVAL_CAP, rtol=args.rtol, atol=args.atol, record=True)
            run_title = f"{title}, open loop from the fixed point"
        written += save(phase_portraits(run, dyn, run_title), f"{base}_phase", formats)
        written += save(energy_figure(run, dyn, run_title), f"{base}_energy", formats)
        written += save(trajectories_figure(one, dyn, title), f"{base}_trajectories", formats)
        g = grf_in_com_frame(one, dyn)
        grfs.append((f"{title}: VPP {height_words(g.vpp[1])} the CoM", g))
        ahead = f"{abs(g.vpp[0]):.4f} m {'ahead of' if g.vpp[0] >= 0 else 'behind'}"
        what = f"open loop: {run.message}" if args.open_loop else "one period of the cycle"
        print(f"{name}: {what}; virtual pivot point {height_words(g.vpp[1], 4)} and {ahead} the CoM")
    if grfs:
        written += save(grf_figure(grfs), Path(args.out) / "grf", formats)
    for path in written:
        print(f"wrote {path}")
    return 0 if grfs else 1


# ---------------------------------------------------------------- hopper continue


def _continue_parser(sub) -> None:
    p = sub.add_parser(
        "continue",
        parents=[_common(json_output=False, progress=True)],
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
    _speed_option(p)
    p.add_argument("--guess", help="start apex state, or a find-gait --json result FILE (default: a search)")
    p.add_argument("--direction", choices=("both", "up", "down"), default="both", help="default both")
    p.add_argument("--ds", type=float, default=0.05, help="first arclength step (default 0.05)")
    p.add_argument("--ds-min", type=float, default=1e-5, help="smallest step (default 1e-5)")
    p.add_argument("--ds-max", type=float, default=0.5, help="largest step (default 0.5)")
    p.add_argument("--max-points", type=int, default=50, help="points per direction (default 50)")
    p.add_argument("--from", dest="lower", type=float, default=-np.inf, help="lowest parameter value")
    p.add_argument("--to", dest="upper", type=float, default=np.inf, help="highest parameter value")
    p.add_argument(
        "--out",
        default="branch",
        help="output folder: branch.csv, branch.json, branch.png (default ./branch)",
    )
    p.set_defaults(run=_continue, default_model="utcs")


def _continue(args: argparse.Namespace) -> int:
    from hopper_pin.continuation.branches import (
        DoubledGaitBranch,
        GaitBranch,
        both_ways,
        branch_rows,
        continue_branch,
    )

    _check_common(args)
    _check_speed(args.speed)
    if not 0 < args.ds_min <= args.ds <= args.ds_max <= 10:
        raise UsageError(
            f"--ds-min, --ds, --ds-max: expected 0 < ds-min <= ds <= ds-max <= 10, got {args.ds_min:g}, {args.ds:g}, {args.ds_max:g}"
        )
    if not 1 <= args.max_points <= 10_000:
        raise UsageError(f"--max-points: expected 1..10000, got {args.max_points}")
    if not args.lower < args.upper:
        raise UsageError(f"--from, --to: expected from < to, got {args.lower:g}, {args.upper:g}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    label, steps = "", 1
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
        hopper, param, speed, u0 = _load(args, args.default_model), args.param, args.speed, None
    problem = (DoubledGaitBranch if steps == 2 else GaitBranch)(
        hopper, param, speed, rtol=args.rtol, atol=args.atol
    )
    guess = _guess(args.guess, hopper) if args.guess else None
    if args.dry_run:
        return 0
    if u0 is None:
        start = _cycle(hopper, args, "search", guess)
        if not start.success:
            raise NoResult(f"no passive cycle to start from ({start.message})")
        u0 = problem.start(start.x)
    options = {"ds": args.ds, "ds_min": args.ds_min, "ds_max": args.ds_max, "max_points": args.max_points,
               "bounds": (args.lower, args.upper)}  # fmt: skip
    with _bar(args.quiet, "continue") as progress:
        if args.switch:
            from hopper_pin.continuation.branches import switch_gait_branch

            problem, branch = switch_gait_branch(
                hopper, param, speed, u0, label, map_options={"rtol": args.rtol, "atol": args.atol},
                progress=progress, **options,
            )  # fmt: skip
        elif args.direction == "both":
            branch = both_ways(problem, u0, progress=progress, **options)
        else:
            branch = continue_branch(
                problem, u0, direction=1.0 if args.direction == "up" else -1.0, progress=progress, **options
            )
    if not branch.points:
        raise NoResult(f"nothing to continue: {branch.message}")
    rows = branch_rows(problem, branch)
    written = _write_branch(out, rows, branch.message, problem, hopper)
    written += _write_restarts(out, branch, problem, hopper)
    values = [r["value"] for r in rows]
    print(
        f"{hopper.name}: {len(rows)} points"
        + (" of a period-2 branch" if problem.steps == 2 else "")
        + f", {param} from {min(values):.6g} to {max(values):.6g} ({branch.message})"
    )
    for r in rows:
        if r["label"]:
            print(
                f"  {r['label']:>2} at {param} = {r['value']:.10g}: {r['unstable']} multiplier(s) outside the unit circle"
            )
    for path in written:
        print(f"wrote {path}")
    return 0


def _write_restarts(out: Path, branch, problem, hopper: Hopper) -> list[Path]:
    """``restart_<k>_<label>.json`` for every labelled point: the robot, the parameter and the
    point, for ``--restart``."""
    from hopper_pin.io.results import write

    written = []
    for k, p in enumerate(branch.points):
        if not p.label:
            continue
        payload = {
            "kind": "branch_point",
            "version": __version__,
            "robot": hopper.spec.to_json(),
            "parameter": problem.parameter,
            "speed": problem.speed,
            "label": p.label,
            "steps": problem.steps,
            "value": p.parameter,
            "u": [float(v) for v in p.u],
            "apex": dict(zip(hopper.layout.section_names, map(float, problem.apex(p.u)))),
        }
        written.append(write(out / f"restart_{k:03d}_{p.label}.json", payload))
    return written


def _read_restart(path: str, param: str | None) -> tuple[Hopper, str, float, np.ndarray, str, int]:
    """The hopper (from the embedded robot), parameter, speed, point, label and map steps (2 on
    a period-2 branch) of a restart file."""
    from hopper_pin.io.results import read_json
    from hopper_pin.model.spec import HopperSpec

    data = read_json(path, "--restart")
    try:
        if data.get("kind") != "branch_point":
            raise ValueError("kind is not branch_point")
        hopper = HopperSpec.from_json(data["robot"]).load()
        name, speed, label = str(data["parameter"]), float(data["speed"]), str(data.get("label", ""))
        steps = int(data.get("steps", 1))
        if steps not in (1, 2):
            raise ValueError(f"steps must be 1 or 2, got {steps}")
        u = np.array(data["u"], dtype=float)
        if u.shape != (hopper.layout.section_size,) or not np.all(np.isfinite(u)):
            raise ValueError(f"u must hold {hopper.layout.section_size} finite numbers")
    except HopperModelError as exc:
        raise InputError(f"--restart {path}: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(
            f"--restart {path}: not a restart file ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    if param and param != name:
        raise UsageError(f"--param {param}: the restart file continues {name}")
    if name != "speed":
        hopper = hopper.with_parameters({name: float(u[-1])})
    return hopper, name, speed, u, label, steps


def _write_branch(out: Path, rows: list[dict], message: str, problem, hopper: Hopper) -> list[Path]:
    """branch.csv and branch.parquet (one row per point; Parquet with pyarrow installed),
    branch.json (the rows, the robot, the message), the branch diagram and the multipliers against
    the parameter (PNG and PDF)."""
    from hopper_pin.io.results import strict_json, write, write_table
    from hopper_pin.viz.plots import branch_figure, multipliers_figure, save

    out.mkdir(parents=True, exist_ok=True)
    written = write_table(rows, out / "branch")
    payload = {"kind": "branch", "version": __version__, "model": hopper.name, "robot": hopper.spec.to_json(),
               "parameter": problem.parameter, "speed": problem.speed, "message": message, "points": rows}  # fmt: skip
    written.append(write(out / "branch.json", strict_json(payload)))
    title = f"{hopper.name.upper()}: branch in {problem.parameter}"
    written += save(branch_figure(rows, problem.parameter, title), out / "branch", ["png", "pdf"])
    written += save(multipliers_figure(rows, problem.parameter, title), out / "multipliers", ["png", "pdf"])
    return written


# ---------------------------------------------------------------- the command and its aliases

SUBCOMMANDS = ("simulate", "find-gait", "view", "plot", "continue", "atlas", "stabilize")


def _parser() -> _Parser:
    p = _Parser(prog="hopper", description="Passive gaits of one-legged hopping robots (hopper-pin).")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__} ({_core_status()})")
    sub = p.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    for add in (_simulate_parser, _find_gait_parser, _view_parser, _plot_parser, _continue_parser):
        add(sub)
    from hopper_pin.cli import atlas, stabilize

    atlas.add_parser(sub, _common)
    stabilize.add_parser(sub, _common)
    return p


def main(argv: Sequence[str] | None = None, prog: str = "hopper", dry_run: bool = False) -> int:
    """Entry point of ``hopper SUBCOMMAND [options]``; returns the exit status. ``dry_run`` stops
    after the arguments, robot and result files are read and checked (for tests)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    name = prog if prog != "hopper" or not argv or argv[0] not in SUBCOMMANDS else f"hopper {argv[0]}"
    debug = "--debug" in argv
    _quiet_broken_pool()
    try:
        parser = _parser()
        if not argv:
            parser.print_help()
            return 2
        args = parser.parse_args(argv)
        if getattr(args, "run", None) is None:
            raise UsageError(f"expected a subcommand: {', '.join(SUBCOMMANDS)}")
        args.dry_run = dry_run
        with _backend(getattr(args, "backend", None)):
            return args.run(args)
    except (UsageError, HopperModelError, InputError) as exc:
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except NoResult as exc:
        print(f"{name}: {_one_line(exc)}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"{name}: error: {_one_line(where)}{_one_line(exc.strerror or exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if debug:
            raise
        first = _one_line(exc)[:200]
        print(
            f"{name}: internal error: {type(exc).__name__}: {first} (a bug: rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 3


def _core_status() -> str:
    """Whether the compiled core is there, for ``--version``."""
    why = unavailable()
    if why is None:
        import pinocchio

        from hopper_pin.engine.codegen import unavailable as generated_unavailable

        gen = generated_unavailable()
        tier = "generated code available" if gen is None else f"no generated code: {gen}"
        return f"compiled core on Pinocchio {pinocchio.__version__}; {tier}"
    return f"Python path only: {why}"


def _quiet_broken_pool() -> None:
    """After Ctrl-C ends a process pool's workers, the pool's thread (Python 3.11) marks every
    queued future broken, also those ``Executor.map`` has already cancelled, and dies printing
    InvalidStateError. That thread's end is expected then, and not shown."""
    from concurrent.futures import InvalidStateError

    previous = threading.excepthook

    if getattr(previous, "hides_broken_pool", False):  # main() ran before in this process
        return

    def hook(args: threading.ExceptHookArgs) -> None:
        if args.exc_type is InvalidStateError and "cancelled" in str(args.exc_value):
            return
        previous(args)

    hook.hides_broken_pool = True
    threading.excepthook = hook


@contextmanager
def _backend(name: str | None):
    """Run with the backend ``name`` (None: as the environment says) in ``HOPPER_PIN_BACKEND``,
    which every map built in this process and its worker processes reads; restored after."""
    before = os.environ.get(BACKEND_ENVIRONMENT)
    os.environ[BACKEND_ENVIRONMENT] = backend_name(name)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(BACKEND_ENVIRONMENT, None)
        else:
            os.environ[BACKEND_ENVIRONMENT] = before


def _one_line(text: object) -> str:
    """``text`` on one printable line (user input echoed in a message may hold control characters)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def _alias(sub: str) -> Callable[[Sequence[str] | None], int]:
    def entry(argv: Sequence[str] | None = None) -> int:
        rest = list(sys.argv[1:] if argv is None else argv)
        if rest[:1] == ["--version"]:
            print(f"hopper-{sub} {__version__} ({_core_status()})")
            return 0
        return main([sub, *rest], prog=f"hopper-{sub}")

    entry.__doc__ = f"Entry point of ``hopper-{sub}`` (``hopper {sub}``)."
    return entry


simulate_main = _alias("simulate")
find_gait_main = _alias("find-gait")
view_main = _alias("view")
plot_main = _alias("plot")

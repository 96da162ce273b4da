"""Command-line tools: ``hopper-simulate``, ``hopper-find-gait``, ``hopper-view``, ``hopper-plot``.

Exit status: 0 success, 1 no result (a fall, no fixed point), 2 bad arguments or robot file.
Every error is one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ._version import __version__
from .errors import HopperModelError
from .model import MODEL_NAMES, Hopper, load
from .spec import HopperSpec


class UsageError(Exception):
    """Bad command-line input; printed as one line, exit status 2."""


class NoResult(Exception):
    """The run worked but found nothing to report (no gait); printed as one line, exit status 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + message
        raise UsageError(message)


def _parser(prog: str, description: str, json_output: bool = True) -> _Parser:
    p = _Parser(prog=prog, description=description)
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--model",
        choices=MODEL_NAMES,
        help="bundled model (default chls for hopper-simulate, utcs for hopper-find-gait)",
    )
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
    p.add_argument("--rtol", type=float, default=1e-8, help="integrator relative tolerance (default 1e-8)")
    p.add_argument("--atol", type=float, default=1e-10, help="integrator absolute tolerance (default 1e-10)")
    if json_output:
        p.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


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


def _run(main: Callable[[list[str]], int], argv: Sequence[str] | None, prog: str) -> int:
    try:
        return main(list(sys.argv[1:] if argv is None else argv))
    except (UsageError, HopperModelError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (NoResult, RuntimeError) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"{prog}: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def _write_json(path: str, payload: dict) -> None:
    Path(path).write_text(json.dumps(payload, indent=2, allow_nan=True) + "\n")


def _fmt(values: Sequence[float], width: int = 11, prec: int = 5) -> str:
    return " ".join(f"{v:>{width}.{prec}g}" for v in values)


# ---------------------------------------------------------------- hopper-simulate


def _simulate(argv: list[str]) -> int:
    from .analysis import apex_energy
    from .dynamics import PinocchioDynamics
    from .hybrid import simulate

    p = _parser(
        "hopper-simulate", "Simulate the hybrid dynamics from an apex state and print each apex reached."
    )
    p.add_argument(
        "--apex", help="apex state z,theta,phi,xdot,thetadot,phidot (default: the model's stored guess)"
    )
    p.add_argument("--steps", type=int, default=5, help="number of apex-to-apex steps (default 5)")
    args = p.parse_args(argv)
    if args.steps < 1:
        raise UsageError(f"--steps: expected a whole number >= 1, got {args.steps}")
    _positive("--rtol", args.rtol)
    _positive("--atol", args.atol)
    hopper = _load(args, "chls")
    if args.apex is not None:
        apex = hopper.layout.parse(args.apex)
    elif hopper.guess is not None:
        apex = hopper.guess
    else:
        raise UsageError(f"--apex: required, {hopper.source} stores no guess")
    dyn = PinocchioDynamics(hopper)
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
        _write_json(
            args.json,
            {
                "version": __version__,
                "model": hopper.name,
                "source": hopper.source,
                "parameters": dict(hopper.values),
                "robot": hopper.spec.to_json(),
                "settings": {"rtol": args.rtol, "atol": args.atol, "steps": args.steps},
                "apex_names": list(names),
                "apexes": [a.tolist() for a in sim.apexes],
                "steps": [
                    {
                        "impact_loss": s.impact_loss,
                        "liftoff_loss": s.liftoff_loss,
                        "stance_time": s.stance_time,
                        "flight_time": s.flight_time,
                        "min_leg_length": s.min_leg_length,
                    }
                    for s in sim.steps
                ],
                "events": [
                    {
                        "kind": e.kind,
                        "t": e.t,
                        "before": e.before.tolist(),
                        "after": e.after.tolist(),
                        "energy_before": e.energy_before,
                        "energy_after": e.energy_after,
                        "impulse": None if e.impulse is None else e.impulse.tolist(),
                    }
                    for e in sim.events
                ],
                "fall": None
                if sim.fall is None
                else {
                    "reason": sim.fall.reason,
                    "t": sim.fall.t,
                    "phase": sim.fall.phase,
                    "message": sim.fall.message,
                },
            },
        )
    return 0 if sim.success else 1


def simulate_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hopper-simulate``."""
    return _run(_simulate, argv, "hopper-simulate")


# ---------------------------------------------------------------- hopper-find-gait


def _find_gait(argv: list[str]) -> int:
    from .gait import find_gait
    from .report import gait_table

    p = _parser("hopper-find-gait", "Find a passive limit cycle by Newton's method on the apex Poincare map.")
    p.add_argument("--speed", type=float, default=5.0, help="forward speed xdot at apex, m/s (default 5)")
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
    p.add_argument("--eps", type=float, default=1e-6, help="finite-difference step for DP (default 1e-6)")
    p.add_argument("--workers", type=int, default=None, help="processes for the scan (default: up to 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    for name in ("rtol", "atol", "tol", "eps"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    if not 0 < args.rho <= 1:
        raise UsageError(f"--rho: expected 0 < rho <= 1, got {args.rho}")
    if args.max_iter < 0:
        raise UsageError(f"--max-iter: expected a whole number >= 0, got {args.max_iter}")
    if not np.isfinite(args.speed):
        raise UsageError(f"--speed: expected a finite number, got {args.speed}")
    hopper = _load(args, "utcs")
    layout = hopper.layout
    guess = None
    if args.guess:
        guess = (
            _read_result(args.guess, "--guess", hopper)[1]
            if Path(args.guess).is_file()
            else layout.parse(args.guess, "--guess")
        )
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
        workers=args.workers,
        progress=not args.quiet,
    )
    print(gait_table(result))
    if args.json:
        _write_json(args.json, result.to_json())
    return 0 if result.success else 1


def find_gait_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hopper-find-gait``."""
    return _run(_find_gait, argv, "hopper-find-gait")


# ---------------------------------------------------------------- hopper-view


def _read_result(path: str, option: str, hopper: Hopper | None = None) -> tuple[dict, np.ndarray, Hopper]:
    """A ``hopper-find-gait --json`` file: its data, best apex state and the hopper it describes.

    The hopper is rebuilt from the robot description embedded in the file (plain URDF and its
    hash; no xacro, no other file is read) unless ``hopper`` is given.
    """
    try:
        data = json.loads(Path(path).read_text())
        fp = data["fixed_points"][0]
        if hopper is None:
            spec = HopperSpec.from_json(data["robot"]).with_overrides(fp.get("free_parameters", {}))
            hopper = spec.load()
        apex = np.array([fp["apex"][n] for n in hopper.layout.section_names], dtype=float)
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot read: {exc.strerror or exc}") from None
    except HopperModelError as exc:
        raise UsageError(f"{option} {path}: {exc}") from None
    except (ValueError, KeyError, IndexError, TypeError, AttributeError, RecursionError) as exc:
        raise UsageError(
            f"{option} {path}: not a hopper-find-gait --json result with a fixed point ({type(exc).__name__}: {str(exc)[:80]})"
        ) from None
    return data, apex, hopper


def _gait_source(args: argparse.Namespace, default_model: str) -> tuple[Hopper, np.ndarray]:
    """The hopper and apex state to show: ``--result FILE``, ``--apex STATE`` or a new search."""
    if args.result:
        hopper = _load(args, default_model) if (args.urdf or args.model) else None
        _, apex, hopper = _read_result(args.result, "--result", hopper)
        return hopper, apex
    hopper = _load(args, default_model)
    if args.apex:
        return hopper, hopper.layout.parse(args.apex)
    from .gait import find_gait

    result = find_gait(hopper, args.forward_speed, rtol=args.rtol, atol=args.atol, progress=not args.quiet)
    if not result.success:
        raise NoResult(f"no gait found for {hopper.name} ({result.message}); give --apex or --result")
    return hopper, result.best.apex


def _view(argv: list[str]) -> int:
    import signal
    import time

    from .dynamics import PinocchioDynamics
    from .hybrid import simulate
    from .viz import HopperScene, MeshcatServer, frames_from, write_html

    p = _parser(
        "hopper-view",
        "Animate a gait in the browser with Meshcat, or write it as an offline HTML file.",
        json_output=False,
    )
    p.add_argument("--result", metavar="FILE", help="a hopper-find-gait --json result to show")
    p.add_argument("--apex", help="simulate from this apex state z,theta,phi,xdot,thetadot,phidot")
    p.add_argument(
        "--forward-speed", type=float, default=5.0, help="forward speed for the gait search, m/s (default 5)"
    )
    p.add_argument(
        "--cycles", type=int, default=5, help="apex-to-apex cycles to show (default 5; fewer if it falls)"
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="playback speed factor, < 1 for slow motion (default 1)"
    )
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second (default 30)")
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
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    for name in ("speed", "fps", "rtol", "atol"):
        _positive(f"--{name}", getattr(args, name))
    if args.cycles < 1 or args.loops < 1 or args.wait < 0:
        raise UsageError("--cycles and --loops: expected whole numbers >= 1, --wait >= 0")
    hopper, apex = _gait_source(args, "utcs")
    dyn = PinocchioDynamics(hopper)
    sim = simulate(dyn, apex, args.cycles, rtol=args.rtol, atol=args.atol, record=True)
    if len(sim.trajectory.t) < 2:
        raise UsageError(f"nothing to show: {sim.message}")
    frames = frames_from(sim, dyn, args.fps, args.speed)
    print(f"{hopper.name}: {sim.message}; {len(frames.t)} frames")
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    with MeshcatServer() as server:
        scene = HopperScene(hopper, server.visualizer(), com_trace=sim.trajectory.y[:, :2])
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


def view_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hopper-view``."""
    return _run(_view, argv, "hopper-view")


# ---------------------------------------------------------------- hopper-plot


def _plot(argv: list[str]) -> int:
    from .dynamics import PinocchioDynamics
    from .gait import SURVIVAL_CAP, find_gait
    from .hybrid import simulate
    from .plots import energy_figure, grf_figure, grf_in_com_frame, phase_portraits, save, trajectories_figure

    p = _Parser(
        prog="hopper-plot", description="The paper's figures for one or several models, as PNG and PDF."
    )
    p.add_argument(
        "--models",
        nargs="+",
        choices=MODEL_NAMES,
        default=list(MODEL_NAMES),
        help="models (default: all five)",
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="override a parameter of every model"
    )
    p.add_argument("--speed", type=float, default=5.0, help="forward speed, m/s (default 5)")
    p.add_argument("--out", default="figures", help="output folder (default ./figures)")
    p.add_argument("--formats", default="png,pdf", help="comma-separated formats (default png,pdf)")
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=1e-10)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    args = p.parse_args(argv)
    formats = [f.strip() for f in args.formats.split(",") if f.strip()]
    if not formats or any(f not in ("png", "pdf", "svg") for f in formats):
        raise UsageError(f"--formats {args.formats!r}: expected a comma-separated list of png, pdf, svg")
    overrides = _overrides(args.set)
    written: list[Path] = []
    grfs = []
    for name in args.models:
        hopper = load(name, overrides=overrides)
        result = find_gait(hopper, args.speed, rtol=args.rtol, atol=args.atol, progress=not args.quiet)
        if not result.success:
            print(f"{name}: no cycle ({result.message}); no figures")
            continue
        dyn = PinocchioDynamics(hopper)
        sim = simulate(dyn, result.best.apex, SURVIVAL_CAP, rtol=args.rtol, atol=args.atol, record=True)
        title = name.upper()
        base = Path(args.out) / name
        written += save(phase_portraits(sim, dyn, title), f"{base}_phase", formats)
        written += save(energy_figure(sim, dyn, title), f"{base}_energy", formats)
        written += save(trajectories_figure(sim, dyn, title), f"{base}_trajectories", formats)
        g = grf_in_com_frame(sim, dyn)
        grfs.append((f"{title}: VPP {g.vpp[1]:+.3f} m above the CoM", g))
        print(
            f"{name}: {sim.message}; virtual pivot point {g.vpp[1]:+.4f} m above the CoM, {g.vpp[0]:+.4f} m ahead"
        )
    if grfs:
        written += save(grf_figure(grfs), Path(args.out) / "grf", formats)
    for path in written:
        print(f"wrote {path}")
    return 0 if grfs else 1


def plot_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hopper-plot``."""
    return _run(_plot, argv, "hopper-plot")


if __name__ == "__main__":  # python -m hopper_pin.cli {simulate,find-gait,view,plot} ...
    _commands = {"simulate": simulate_main, "find-gait": find_gait_main, "view": view_main, "plot": plot_main}
    if len(sys.argv) < 2 or sys.argv[1] not in _commands:
        print("usage: python -m hopper_pin.cli {simulate,find-gait,view,plot} [options]", file=sys.stderr)
        sys.exit(2)
    sys.exit(_commands[sys.argv[1]](sys.argv[2:]))

"""What the commands share: their errors, the options they have in common (each declared once,
with one default), loading the robot, worker pools and progress bars.

Only the standard library and :mod:`hopper_pin.settings` are imported at the top, so that building
the parsers (``hopper --help``) loads nothing heavy; the library is imported where a command runs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.settings import (
    BACKENDS,
    DEFAULT_ATOL,
    DEFAULT_MONODROMY,
    DEFAULT_RTOL,
    DEFAULT_SPEED,
    FD_ATOL,
    FD_RTOL,
    MAX_SPEED,
    MODEL_NAMES,
    MONODROMY_METHODS,
    Tolerances,
    check_tolerances,
)

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.model import Hopper

LOCAL_DASHBOARD = "127.0.0.1:8787"
"""Where a Dask LocalCluster's dashboard listens (when the port is free)."""


@dataclass(frozen=True)
class MapOptions:
    """How the commands' return maps are integrated: solve_ivp's relative and absolute
    tolerances, and the engine (``--backend``; None: auto, the compiled core where it is installed)."""

    rtol: float
    atol: float
    backend: str | None

    @property
    def tolerances(self) -> Tolerances:
        """The tolerances as the library takes them (central differences at their defaults)."""
        return Tolerances(self.rtol, self.atol)

    @property
    def body_backend(self) -> str | None:
        """The backend of a body with several feet: UsageError for ``generated``, the hoppers' tier."""
        if self.backend == "generated":
            raise UsageError(
                "--backend generated: the generated tier takes one-footed hoppers only; a body runs on "
                "--backend compiled or python"
            )
        return self.backend


class UsageError(Exception):
    """Bad command-line input; printed as one line, exit status 2."""


class NoResult(Exception):
    """The run worked but found nothing to report (no gait); printed as one line, exit status 1."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (:class:`UsageError`), not usage and exit."""

    def error(self, message: str) -> None:
        raise UsageError(message)


def shared_options(
    models: bool = True, json_output: bool = True, progress: bool = False, tolerances: bool = True
) -> Parser:
    """The options the commands share (a parent parser), bound to the library's defaults; a
    command that integrates at tolerances of its own (``stabilize``) has no ``--rtol``/``--atol``."""
    p = Parser(add_help=False)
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
    if tolerances:
        p.add_argument(
            "--rtol",
            type=float,
            default=None,
            help=f"integrator relative tolerance (default {DEFAULT_RTOL:g}; a body with several feet: {FD_RTOL:g})",
        )
        p.add_argument(
            "--atol",
            type=float,
            default=None,
            help=f"integrator absolute tolerance (default {DEFAULT_ATOL:g}; a body with several feet: {FD_ATOL:g})",
        )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="return maps on the compiled core, on the core with generated code (CasADi, the casadi "
        "extra; built once and cached) or on the Python reference path (default auto: compiled where "
        "it is installed)",
    )
    if json_output:
        p.add_argument("--json", metavar="FILE", help="write the result as JSON to FILE")
    if progress:
        p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show the traceback of an internal error")
    return p


def add_monodromy(p: argparse.ArgumentParser) -> None:
    """``--monodromy`` (hoppers and bodies alike)."""
    p.add_argument(
        "--monodromy",
        choices=MONODROMY_METHODS,
        default=DEFAULT_MONODROMY,
        help="how Newton's Jacobian and DP are computed: the variational equations with saltation "
        "matrices (exact, default) or central differences",
    )


def add_speed(p: argparse.ArgumentParser, bodies: bool = False) -> None:
    """``--speed``; with ``bodies`` its default is None (a body's speed is an unknown unless
    given; a hopper's is :data:`~hopper_pin.settings.DEFAULT_SPEED`)."""
    more = "; a body with several feet: none, the speed is then an unknown" if bodies else ""
    p.add_argument(
        "--speed",
        type=float,
        default=None if bodies else DEFAULT_SPEED,
        help=f"forward speed xdot at the section, m/s (default {DEFAULT_SPEED:g} for a hopper{more})",
    )


def add_workers(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help=f"local processes for {what} (default and at most: the machine's cores; 1 runs in this process)",
    )


def add_scheduler(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"run {what} on a Dask scheduler tcp://HOST:PORT, or 'local' for a Dask LocalCluster on "
        f"127.0.0.1 (dashboard on http://{LOCAL_DASHBOARD} when free)",
    )


def overrides(items: Sequence[str]) -> dict[str, str]:
    """``--set NAME=VALUE`` items as a mapping."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(
                f"--set {item!r}: expected NAME=VALUE with NAME a parameter (e.g. hip.stiffness)"
            )
        out[name.strip()] = value.strip()
    return out


def load_hopper(args: argparse.Namespace, default_model: str) -> Hopper:
    """The robot that ``--model``, ``--urdf`` and ``--set`` name (``default_model`` if neither)."""
    from hopper_pin.model import load

    changes = overrides(args.set)
    if args.urdf:
        return load(args.urdf[0], overrides=changes, xacro_args=args.urdf[1:])
    return load(args.model or default_model, overrides=changes)


BODY_OPTIONS = ("section", "stance", "symmetry", "contact")
"""The options of a body's section and map, which a hopper's command line refuses."""


def hopper_options(
    args: argparse.Namespace, more: Sequence[str] = (), allow: Sequence[str] = ()
) -> tuple[float, str]:
    """A hopper's command line: UsageError where it has a body's option (:data:`BODY_OPTIONS`
    and ``more``, but not ``allow``; ``--section apex``, a hopper's own section, passes); the
    speed and the monodromy with a hopper's defaults where they are not given."""
    for option in (o for o in (*BODY_OPTIONS, *more) if o not in allow):
        value = getattr(args, option, None)
        if value and not (option == "section" and value == "apex"):
            robot = (
                args.urdf[0] if getattr(args, "urdf", None) else (getattr(args, "model", None) or "the model")
            )
            raise UsageError(f"--{option}: an option of bodies with several feet; {robot} is a hopper")
    speed = DEFAULT_SPEED if getattr(args, "speed", None) is None else args.speed
    return speed, getattr(args, "monodromy", DEFAULT_MONODROMY)


def robot_description(args: argparse.Namespace, default_model: str):
    """The parsed robot file that ``--model`` or ``--urdf`` names (xacro runs on a ``--urdf``
    path only)."""
    from hopper_pin.model import read

    if args.urdf:
        return read(args.urdf[0], args.urdf[1:])
    return read(args.model or default_model)


def positive(name: str, value: float) -> None:
    if not (value > 0 and math.isfinite(value)):
        raise UsageError(f"{name}: expected a positive number, got {value}")


def check_shared(args: argparse.Namespace, body: bool = False) -> MapOptions:
    """The tolerances and the backend, checked, and (``--json``) that the output file can be
    written. A body's maps default to the central differences' tolerances (``FD_RTOL``,
    ``FD_ATOL``: its variational equations run along the map's own dense output, at the map's
    tolerances), a hopper's to the paper's."""
    rtol, atol = getattr(args, "rtol", None), getattr(args, "atol", None)
    if rtol is None:
        rtol = FD_RTOL if body else DEFAULT_RTOL
    if atol is None:
        atol = FD_ATOL if body else DEFAULT_ATOL
    check_tolerances(rtol, atol, ("--rtol", "--atol"))
    if getattr(args, "json", None):
        from hopper_pin.io import check_writable

        check_writable(args.json, "--json")
    return MapOptions(rtol, atol, args.backend)


def check_weights(q: float, r: float) -> None:
    """``--q`` and ``--r``, a law's state and input weights: positive and finite."""
    if not (q > 0 and r > 0 and math.isfinite(q) and math.isfinite(r)):
        raise UsageError(f"--q, --r: expected positive weights, got {q}, {r}")


def parse_bounds(items: Sequence[str], names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``--bound INPUT=LOW:HIGH`` items (each input's unit) by input name, ``INPUT`` one of ``names``."""
    out = {}
    for item in items:
        name, sep, rng = item.partition("=")
        low, sep2, high = rng.partition(":")
        try:
            lo, hi = float(low), float(high)
        except ValueError:
            lo = hi = float("nan")
        if not sep or not sep2 or name not in names or not lo < hi:
            raise UsageError(
                f"--bound {item!r}: expected INPUT=LOW:HIGH, LOW < HIGH, INPUT one of {', '.join(names)}"
            )
        out[name] = (lo, hi)
    return out


def check_speed(speed: float) -> None:
    if not abs(speed) <= MAX_SPEED:
        raise UsageError(
            f"--speed: expected a forward speed of at most {MAX_SPEED:g} m/s in size, got {speed:g}"
        )


def check_scheduler(address: str) -> str:
    """``--scheduler``'s address, UsageError unless tcp://HOST:PORT, tls://HOST:PORT or local."""
    if address != "local" and not address.startswith(("tcp://", "tls://")):
        raise UsageError(f"--scheduler {address!r}: expected tcp://HOST:PORT, tls://HOST:PORT or local")
    return address


def workers(requested: int | None) -> int:
    """Worker processes on this machine for ``--workers``: at most (and by default) its cores; a
    note on stderr where the request is capped."""
    cores = os.cpu_count() or 1
    if requested is None:
        return cores
    if requested < 1:
        raise UsageError(f"--workers: expected a whole number >= 1, got {requested}")
    if requested > cores:
        print(f"note: --workers {requested} capped at the {cores} cores of this machine", file=sys.stderr)
        return cores
    return requested


@contextmanager
def pool(count: int) -> Iterator[Executor | None]:
    """A process pool of ``count`` workers (None, run here, for one); on Ctrl-C (or any error) the
    workers (which ignore SIGINT) are ended at once, not at the end of their current task (an atlas
    slice can take minutes), and with them the queued work; they end with this process too."""
    if count <= 1:
        yield None
        return
    from concurrent.futures import ProcessPoolExecutor

    from hopper_pin.processes import pool_worker

    executor = ProcessPoolExecutor(count, initializer=pool_worker)
    try:
        yield executor
    except BaseException:
        for proc in list(getattr(executor, "_processes", {}).values()):
            proc.terminate()
        # With its workers ended the pool's thread fails the queued work (BrokenProcessPool) and
        # ends at once; waiting for it here leaves nothing for the interpreter's exit to join.
        executor.shutdown(wait=True)
        raise
    executor.shutdown()


@contextmanager
def executor(scheduler: str | None, local: int) -> Iterator[tuple[Executor | None, int]]:
    """The executor and its number of workers: a Dask client's for ``scheduler`` (``local``
    workers for a LocalCluster), else a process pool of ``local`` workers (None, run here, for
    one)."""
    if not scheduler:
        with pool(local) as p:
            yield p, local
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--scheduler: needs Dask (pip install 'hopper-pin[dask]')") from None
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(
            n_workers=local, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=LOCAL_DASHBOARD, silence_logs=40,
        )  # fmt: skip
        address = cluster.scheduler_address
    else:
        address = check_scheduler(scheduler)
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


@contextmanager
def progress_bar(quiet: bool, desc: str, unit: str = "it") -> Iterator[Callable[..., None] | None]:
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


def read_result(path: str, option: str, hopper: Hopper | None = None) -> tuple[np.ndarray, Hopper]:
    """A find-gait --json file: its best apex state and the hopper it describes, rebuilt from the
    robot description embedded in the file (plain URDF and its hash; no xacro, no other file is
    read) with the free parameters of that fixed point, unless ``hopper`` is given."""
    from hopper_pin.io import gait_result_from_json, read_json
    from hopper_pin.model import HopperSpec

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


def guess(text: str, hopper: Hopper) -> np.ndarray:
    """``--guess``: a result file (anything that names a file or ends in .json) or a state."""
    if Path(text).is_file() or text.endswith(".json") or os.sep in text:
        return read_result(text, "--guess", hopper)[0]
    return hopper.layout.parse(text, "--guess")


def passive_cycle(
    hopper: Hopper,
    speed: float,
    maps: MapOptions,
    quiet: bool,
    desc: str,
    guess: np.ndarray | None = None,
    monodromy: str = DEFAULT_MONODROMY,
):
    """The gait at ``speed`` (fixed point only) that view, plot and continue start from."""
    from hopper_pin.gaits import find_gait

    with progress_bar(quiet, desc) as progress:
        return find_gait(
            hopper, speed, guess=guess, tolerances=maps.tolerances, analysis="fixed_point", monodromy=monodromy,
            progress=progress, backend=maps.backend,
        )  # fmt: skip


def one_line(text: object) -> str:
    """``text`` on one printable line (user input echoed in a message may hold control characters)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def add_guess(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--guess",
        help="the start: a hopper's apex state z,theta,phi,xdot,thetadot,phidot (xdot is set to --speed) or a "
        "body's section state in the order of its section's coordinates, or a find-gait --json result FILE "
        "(default: the file's stored guess; where there is none, or it finds no cycle, a scan)",
    )


def add_apex(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--apex", help="apex state, e.g. z,theta,phi,xdot,thetadot,phidot (default: the stored guess)"
    )


def add_tol(p: argparse.ArgumentParser) -> None:
    p.add_argument("--tol", type=float, default=1e-10, help="fixed-point residual tolerance (default 1e-10)")


def add_max_points(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--max-points", type=int, default=200, help="continuation points per direction (default 200)"
    )


def add_out(p: argparse.ArgumentParser, default: str, what: str) -> None:
    p.add_argument("--out", default=default, help=f"output folder: {what} (default ./{default})")


def check_max_points(count: int) -> None:
    if not 1 <= count <= 10_000:
        raise UsageError(f"--max-points: expected 1..10000, got {count}")


def check_out(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    return out

"""The generated tier of the compiled core: C code that CasADi generates from Pinocchio's own
algorithms on ``casadi::SX``, per model and parameter set, compiled and cached on disk.

Two programs are compiled with the system C++ compiler, both cached under :func:`cache_dir`:

1. once per machine (per version of ``_core/codegen.cpp``, CasADi and Pinocchio), the generator:
   ``_core/codegen.cpp`` against the ``pin`` wheel's headers and libraries and the ``casadi``
   wheel's C++ library, in three parts at once where the memory holds them
   (:data:`GENERATOR_PARTS`). It takes minutes (templates of Pinocchio on ``casadi::SX``; the
   documentation's benchmarks page has the time);
2. once per model (its serialization, so every parameter set is its own model), the generator's
   C output as a shared library (``cc -O3``): ``hopper_stance_terms(q, v)``
   (M, h, the contact point's x and z Jacobian rows, its drift acceleration),
   ``hopper_flight_acc(q, v, tau)`` (ABA on the model with the held joints locked), and their
   exact Jacobians ``hopper_stance_jac`` and ``hopper_flight_jac`` (CasADi's algorithmic
   differentiation) for the variational equations.

The core loads the library (``Core.load_generated``) and :func:`attach` checks it against the
direct Pinocchio calls at sample states before it is used (``Core.check_generated``: the
accelerations, ground forces and both phases' flow Jacobians, at most :data:`CHECK_TOLERANCE`
apart); a library that fails the check is refused and the core keeps its direct calls. The
impact, its Jacobian and the guards' gradients stay on direct calls (once per event).

Needs the optional ``casadi`` extra (``pip install -e '.[casadi]'``: CasADi, and Eigen's headers
from ``cmeel-eigen``, which the ``pin`` wheel does not ship) and a C/C++ compiler.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pinocchio

CACHE_ENVIRONMENT = "HOPPER_PIN_CACHE"
CHECK_TOLERANCE = 1e-9
"""Largest relative difference between generated and direct accelerations and forces."""
SOURCE = Path(__file__).resolve().parent / "_core" / "codegen.cpp"
GENERATOR_TIMEOUT = 3600.0
"""Seconds the generator's compilation may take before it is given up."""
GENERATOR_PARTS = (1, 2, 3)
"""The generator's source in parts compiled at once (``HOPPER_CODEGEN_PART`` in codegen.cpp)."""
GENERATOR_PART_MEMORY = 3.5e9
"""Bytes one part's compiler may need (the stance part peaked at 3.4 GB with GCC 12)."""
LIBRARY_TIMEOUT = 300.0
"""Seconds one model's generation and compilation may take."""
# Pinocchio's compile definitions (its CMake package's INTERFACE_COMPILE_DEFINITIONS).
_DEFINES = (
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
)


class GenerationError(RuntimeError):
    """The generated tier cannot be built or loaded here (the message says why)."""


def cache_dir() -> Path:
    """Where generated code is kept: ``$HOPPER_PIN_CACHE``, else ``$XDG_CACHE_HOME/hopper-pin``,
    else ``~/.cache/hopper-pin``."""
    if os.environ.get(CACHE_ENVIRONMENT):
        return Path(os.environ[CACHE_ENVIRONMENT])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hopper-pin"


def _compilers() -> tuple[str, str] | None:
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    return (cxx, cc) if cxx and cc else None


def unavailable() -> str | None:
    """None when the generated tier can be built here, else why not."""
    try:
        import casadi  # noqa: F401
        import cmeel  # noqa: F401
    except ImportError as err:
        return f"CasADi is not installed ({err}); pip install -e '.[casadi]'"
    if not SOURCE.is_file():
        return f"the generator's source {SOURCE} is missing"
    cmeel_prefix, _ = _prefixes()
    if not (cmeel_prefix / "include" / "eigen3" / "Eigen" / "Core").is_file():
        return f"Eigen's headers (cmeel-eigen) are not in {cmeel_prefix}; pip install -e '.[casadi]'"
    if _compilers() is None:
        return "no C and C++ compiler found (set CC and CXX)"
    return None


def _prefixes() -> tuple[Path, Path]:
    import casadi
    import cmeel

    return Path(cmeel.__path__[0] + ".prefix"), Path(casadi.__file__).resolve().parent


def _generator_key() -> str:
    import casadi

    text = SOURCE.read_bytes() + f"|casadi {casadi.__version__}|pin {pinocchio.__version__}".encode()
    return hashlib.sha256(text).hexdigest()[:16]


def _private_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as err:
        raise GenerationError(
            f"generated code: cannot make the cache folder {path} ({err}); set {CACHE_ENVIRONMENT}"
        ) from None
    return path


def _run(command: list[str], what: str, timeout: float, cwd: Path | None = None) -> None:
    _run_all([command], what, timeout, cwd)


def _run_all(
    commands: list[list[str]], what: str, timeout: float, cwd: Path | None = None, jobs: int | None = None
) -> None:
    """Run ``commands``, at most ``jobs`` at once (default all); GenerationError with the first
    failure's first error line, or after ``timeout`` seconds for them all. Each runs in a process
    group of its own, which ends (the compiler with the programs it started) on an error, a
    timeout or Ctrl-C."""
    jobs = len(commands) if jobs is None else max(1, jobs)
    end = time.monotonic() + timeout
    with tempfile.TemporaryDirectory() as logs:
        running, queued = [], list(enumerate(commands))
        try:
            waiting = []
            while queued or waiting:
                while queued and len(waiting) < jobs:
                    k, command = queued.pop(0)
                    log = open(Path(logs) / f"{k}.txt", "w+")
                    try:
                        process = subprocess.Popen(
                            command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=log, process_group=0
                        )
                    except OSError as err:
                        log.close()
                        raise GenerationError(f"{what}: {err}") from None
                    running.append((process, log))
                    waiting.append((process, log))
                for process, log in list(waiting):
                    code = process.poll()
                    if code is None:
                        continue
                    waiting.remove((process, log))
                    if code != 0:
                        log.seek(0)
                        lines = log.read().splitlines()
                        errors = [line for line in lines if "error" in line.lower()]
                        raise GenerationError(f"{what} failed ({(errors or lines or ['?'])[0][:300]})")
                if waiting:
                    if time.monotonic() > end:
                        raise GenerationError(f"{what}: gave up after {timeout:g} s")
                    time.sleep(0.05)
        finally:
            for process, log in running:
                if process.poll() is None:
                    os.killpg(process.pid, signal.SIGKILL)  # the compiler driver and its cc1plus
                    process.wait()
                log.close()


def generator(quiet: bool = False) -> Path:
    """The generator program, compiled on first use (minutes; said on stderr unless ``quiet``) and
    cached."""
    why = unavailable()
    if why is not None:
        raise GenerationError(f"generated code: {why}")
    target = cache_dir() / f"generator-{_generator_key()}" / "codegen"
    if target.is_file():
        return target
    folder = _private_dir(target.parent)
    with _locked(folder):
        if target.is_file():  # another process built it while this one waited
            return target
        _build_generator(target, quiet)
    return target


@contextmanager
def _locked(folder: Path):
    """One builder per folder at a time (processes of a pool or an atlas start together)."""

    with open(folder / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


def _build_generator(target: Path, quiet: bool) -> None:
    folder = target.parent
    cmeel_prefix, casadi_dir = _prefixes()
    cxx, _ = _compilers()
    if not quiet:
        print(
            f"hopper-pin: compiling the code generator once for this machine (about 2 minutes on 2 cores, 4.5 on one) into {folder}",
            file=sys.stderr,
            flush=True,
        )
    flags = ["-std=c++17", "-O1", *_DEFINES, f"-I{cmeel_prefix / 'include'}",
             f"-I{cmeel_prefix / 'include' / 'pinocchio' / 'deprecated'}", f"-I{cmeel_prefix / 'include' / 'eigen3'}",
             f"-I{casadi_dir / 'include'}"]  # fmt: skip
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        built = Path(tmp) / "codegen"
        parts = [Path(tmp) / f"part{k}.o" for k in GENERATOR_PARTS]
        _run_all(
            [[cxx, *flags, f"-DHOPPER_CODEGEN_PART={k}", "-c", str(SOURCE), "-o", str(o)]
             for k, o in zip(GENERATOR_PARTS, parts)],
            "compiling the code generator", GENERATOR_TIMEOUT, jobs=_compile_jobs(),
        )  # fmt: skip
        _run(
            [cxx, *map(str, parts), "-o", str(built), f"-L{cmeel_prefix / 'lib'}", f"-L{casadi_dir}",
             "-lpinocchio_default", "-lboost_serialization", "-lcasadi",
             f"-Wl,-rpath,{cmeel_prefix / 'lib'}", f"-Wl,-rpath,{casadi_dir}"],
            "linking the code generator", GENERATOR_TIMEOUT,
        )  # fmt: skip
        _publish(built, target)


def _compile_jobs() -> int:
    """How many of the generator's parts to compile at once: as many as the available memory
    holds (:data:`GENERATOR_PART_MEMORY` each), at least one. More parts than cores still finish
    sooner (the short part fills the gaps), so the cores do not limit it."""
    try:
        with open("/proc/meminfo") as f:
            fields = dict(line.split(":", 1) for line in f)
        memory = int(fields["MemAvailable"].split()[0]) * 1024
    except (OSError, KeyError, ValueError):
        return 1
    return max(1, int(memory // GENERATOR_PART_MEMORY))


def _publish(built: Path, target: Path) -> None:
    """Move a finished file into place atomically, so that no reader sees half of it."""
    try:
        os.replace(built, target)
    except OSError as err:
        raise GenerationError(f"generated code: cannot write {target} ({err})") from None


def library(model_text: str, flight_text: str, contact_frame: int, quiet: bool = False) -> Path:
    """The shared library of generated code for one model (Pinocchio serializations of the model
    and of its flight model, "" for none; the contact frame's index), built on first use."""
    program = generator(quiet)
    key = hashlib.sha256(
        f"{program.parent.name}|{contact_frame}|".encode() + model_text.encode() + b"|" + flight_text.encode()
    ).hexdigest()[:24]
    target = cache_dir() / "models" / f"terms-{key}.so"
    if target.is_file():
        return target
    folder = _private_dir(target.parent)
    with _locked(folder):
        if not target.is_file():
            _build_library(program, target, model_text, flight_text, contact_frame)
    return target


def _build_library(
    program: Path, target: Path, model_text: str, flight_text: str, contact_frame: int
) -> None:
    _, cc = _compilers()
    with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
        tmp = Path(tmp)
        (tmp / "model.txt").write_text(model_text)
        flight = "-"
        if flight_text:
            (tmp / "flight.txt").write_text(flight_text)
            flight = str(tmp / "flight.txt")
        _run([str(program), str(tmp / "model.txt"), flight, str(contact_frame), str(tmp)],
             "generating the model's code", LIBRARY_TIMEOUT)  # fmt: skip
        built = tmp / "terms.so"
        _run([cc, "-O3", "-fPIC", "-shared", str(tmp / "hopper_terms.c"), "-o", str(built), "-lm"],
             "compiling the model's generated code", LIBRARY_TIMEOUT)  # fmt: skip
        _publish(built, target)


def sample_states(n: int, count: int = 8, seed: int = 0) -> np.ndarray:
    """States ``[q, v]`` (rows) at which the generated code is checked: joint values within
    +-0.6 (rad or m) about 0 with the base 1 m up, velocities within +-3 (fixed seed)."""
    rng = np.random.default_rng(seed)
    Y = np.hstack((rng.uniform(-0.6, 0.6, (count, n)), rng.uniform(-3.0, 3.0, (count, n))))
    Y[:, 1] += 1.0
    return Y


def attach(core, model_text: str, flight_text: str, contact_frame: int, quiet: bool = False) -> None:
    """Load the model's generated code into ``core`` and check it against the direct calls;
    GenerationError (and ``core`` keeps its direct calls) where it cannot be built, loaded or
    does not agree."""
    path = library(model_text, flight_text, contact_frame, quiet)
    try:
        core.load_generated(str(path))
    except (ValueError, RuntimeError) as err:
        raise GenerationError(f"generated code {path}: {err}") from None
    worst = core.check_generated(sample_states(core.n))
    if not worst <= CHECK_TOLERANCE:
        core.unload_generated()
        raise GenerationError(
            f"generated code {path}: differs from the direct Pinocchio calls by {worst:.2g} (relative), "
            f"above {CHECK_TOLERANCE:g}; refused (delete the file to rebuild it)"
        )


def main() -> int:
    """``python -m hopper_pin.engine.codegen``: compile the generator now (once per machine) rather than
    at the first ``--backend generated``; says why not where the tier is unavailable (exit 0:
    hopper-pin runs without it)."""
    why = unavailable()
    if why is not None:
        print(f"hopper-pin: the generated tier is not available: {why}")
        return 0
    try:
        print(f"hopper-pin: code generator ready: {generator()}")
    except GenerationError as err:
        print(f"hopper-pin: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

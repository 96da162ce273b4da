"""Where and when a script's results were made: the block every result JSON of ``scripts/`` carries.

The documentation's results pages (``docs/generate.py``) print it under each table, so that a
measurement is never quoted without its machine, its date, its commit and the command that made it.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def machine() -> str:
    """The CPU's model name, the core count and the versions that set the numbers."""
    import numpy as np
    import pinocchio

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"pin {pinocchio.__version__}"
    )


def _commit() -> str:
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" (with uncommitted changes)" if dirty else "")


def provenance(script: str, argv: list[str] | None) -> dict:
    """The block a result JSON carries: the script and its arguments, the date (UTC), the
    machine, the commit, hopper-pin's version and the engine asked for."""
    import hopper_pin

    return {
        "script": f"scripts/{script}",
        "arguments": list(sys.argv[1:] if argv is None else argv),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
        "machine": machine(),
        "commit": _commit(),
        "version": hopper_pin.__version__,
        "backend": os.environ.get("HOPPER_PIN_BACKEND", "auto"),
    }


def _strict(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if hasattr(value, "item"):  # a numpy scalar
        return _strict(value.item())
    return value


def write_json(path: Path, payload: dict) -> None:
    """``payload`` as indented, strict JSON (a number that is not finite is ``null``) at ``path``,
    its folder made."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_strict(payload), indent=1, allow_nan=False) + "\n")

#!/usr/bin/env python3
"""How long the install takes: ``pip install`` of this checkout into a fresh venv with a fresh
build folder (the compiled core built from scratch), and the generated tier's code generator
compiled into a fresh cache (``python -m hopper_pin.engine.codegen``). Writes ``--json FILE``
for the documentation's benchmarks page."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from provenance import ROOT, provenance, write_json


def timed(command: list[str], env: dict | None = None) -> float:
    """Seconds of wall time ``command`` took (it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, required=True, metavar="FILE")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        pip = [str(venv / "bin" / "pip"), "install", "-q"]
        install = timed([*pip, "-C", f"build-dir={tmp}/build", f"{ROOT}[casadi]"])
        env = os.environ | {"HOPPER_PIN_CACHE": f"{tmp}/cache"}
        codegen = timed([str(venv / "bin" / "python"), "-m", "hopper_pin.engine.codegen"], env)
    found = {"install_seconds": install, "codegen_seconds": codegen, "cores": os.cpu_count()}
    print(found)
    write_json(args.json, {"provenance": provenance("bench_build.py", argv), "settings": {}, "build": found})
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The JSON that ``find-gait``, ``continue``, ``atlas`` and ``stabilize`` write for the paper's five
models, kept under ``tests/data/golden/`` so that a move of the code can be checked against what
the code wrote before it (``test_golden.py``).

``python tests/golden.py`` writes the files anew (only after a change that is meant to move
them); the test runs the same commands and compares.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

MODELS = ("chls", "chcs", "utls", "utcs", "utes")
GOLDEN = Path(__file__).parent / "data" / "golden"
VOLATILE = {"version", "elapsed", "seconds", "time", "timing", "timings", "started", "wall_time"}
"""Keys that hold timings or versions, dropped before the comparison."""


def _foot(model: str) -> list[str]:
    return ["--set", "foot.radius=0.05"] if model == "chcs" else []


def cases() -> dict[str, tuple[list[str], str]]:
    """``name -> (hopper arguments with {out} for the output folder, the JSON file in it)``."""
    out: dict[str, tuple[list[str], str]] = {}
    for m in MODELS:
        common = ["--model", m, *_foot(m)]
        out[f"find_gait_{m}"] = (["find-gait", *common, "--quiet", "--json", "{out}/gait.json"], "gait.json")
        out[f"continue_{m}"] = (
            ["continue", *common, "--param", "speed", "--max-points", "4", "--quiet", "--out", "{out}"],
            "branch.json",
        )
        out[f"stabilize_{m}"] = (
            [
                "stabilize",
                *common,
                "--hops",
                "20",
                "--ground-noise",
                "0.002",
                "--contact",
                "bilateral",
                "--preview",
                "--json",
                "{out}/stabilize.json",
            ],
            "stabilize.json",
        )
    out["atlas_utcs"] = (
        ["atlas", "--model", "utcs", "--grid", "speed=4.5:5.5:3", "--grid", "hip.stiffness=9:11:2",
         "--scan", "coarse", "--max-points", "20", "--workers", "1", "--export", "csv", "--quiet",
         "--out", "{out}"],
        "atlas.csv",
    )  # fmt: skip
    return out


def strip(value):
    """``value`` without the keys in :data:`VOLATILE`, at any depth, and robot files' ``source``
    paths by their file name (the checkout's folder differs between machines)."""
    if isinstance(value, dict):
        return {
            k: Path(v).name if k == "source" and isinstance(v, str) else strip(v)
            for k, v in value.items()
            if k not in VOLATILE
        }
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def read_output(path: Path):
    """A JSON file as data, a CSV file as its rows (lists of strings)."""
    if path.suffix == ".csv":
        import csv

        with path.open(newline="") as f:
            return [row for row in csv.reader(f)]
    return strip(json.loads(path.read_text()))


def run(name: str, folder: Path):
    """Run the case ``name`` with its output in ``folder``; ``(exit status, the output as data)``."""
    from hopper_pin.cli.command import main

    argv, file = cases()[name]
    folder.mkdir(parents=True, exist_ok=True)
    code = main([a.replace("{out}", str(folder)) for a in argv])
    return code, read_output(folder / file)


def write_all() -> None:
    import contextlib
    import io
    import tempfile

    GOLDEN.mkdir(parents=True, exist_ok=True)
    for name in cases():
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
            code, data = run(name, Path(tmp))
        (GOLDEN / f"{name}.json").write_text(json.dumps({"exit": code, "output": data}, indent=1) + "\n")
        print(f"{name}: exit {code}", file=sys.stderr)


if __name__ == "__main__":
    write_all()

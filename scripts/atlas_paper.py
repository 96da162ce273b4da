#!/usr/bin/env python3
"""Atlases of the paper's five models over speed x hip stiffness, point foot and 5 cm foot.

Each atlas is ``hopper atlas`` over speed 2..8 m/s (7 values) and the hip stiffness from a
quarter to four times the model's own (5 values, log), with the coarse scan, into
``OUT/<model>_r<radius>/`` (resumable: rerun to finish). The summary table (Markdown, also
written to ``OUT/summary.md``) gives per atlas the cells with a passive cycle, those whose cycle
needs no pulling ground, the speed and stiffness ranges of the cycles, the smallest spectral
radius and the special points found.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pyarrow.parquet as pq

import hopper_pin as hp
from hopper_pin.cli.command import main as hopper

MODELS = ("chls", "chcs", "utls", "utcs", "utes")


def run_one(model: str, radius: float, out: Path, workers: int) -> Path:
    k = float(hp.load(model).value("hip.stiffness"))
    folder = out / f"{model}_r{radius:g}"
    code = hopper([
        "atlas", "--model", model, "--set", f"foot.radius={radius}",
        "--grid", "speed=2:8:7", "--grid", f"hip.stiffness={k / 4:g}:{k * 4:g}:5:log",
        "--scan", "coarse", "--workers", str(workers), "--out", str(folder), "--quiet",
    ])  # fmt: skip
    if code != 0:
        raise SystemExit(f"atlas {model} r={radius}: exit status {code}")
    return folder


def summary(model: str, radius: float, folder: Path) -> str:
    rows = pq.read_table(folder / "atlas.parquet").to_pylist()
    cycles = [r for r in rows if r["kind"] == "cell" and r["passive"]]
    cells = {(r["speed"], r["hip.stiffness"]) for r in cycles}
    pushing = {
        (r["speed"], r["hip.stiffness"]) for r in cycles if r["min_grf_z"] is not None and r["min_grf_z"] >= 0
    }
    total = len({(r["speed"], r["hip.stiffness"]) for r in rows if r["kind"] in ("cell", "empty")})
    specials = sorted({r["label"] for r in rows if r["kind"] == "special" and r["label"] != "EP"})
    if cycles:
        speeds = sorted({c[0] for c in cells})
        ks = sorted({c[1] for c in cells})
        radius_min = min(r["mu0_abs"] for r in cycles)
        spans = f"{speeds[0]:g}-{speeds[-1]:g} | {ks[0]:.4g}-{ks[-1]:.4g} | {radius_min:.3g}"
    else:
        spans = "- | - | -"
    return (
        f"| {model} | {radius:g} | {len(cells)} of {total} | {len(pushing)} | {spans} | "
        f"{', '.join(specials) or '-'} |"
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="atlases", help="output folder (default ./atlases)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--radii", default="0,0.05", help="foot radii, comma-separated (default 0,0.05)")
    args = p.parse_args()
    out = Path(args.out)
    lines = [
        "| model | foot r (m) | cells with a passive cycle | of them, ground never pulls | speeds (m/s) "
        "| hip stiffness | smallest spectral radius | special points |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for model in args.models.split(","):
        for radius in map(float, args.radii.split(",")):
            folder = run_one(model, radius, out, args.workers)
            lines.append(summary(model, radius, folder))
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    (out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

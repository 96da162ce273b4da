#!/usr/bin/env python3
"""Atlases of the paper's five models over speed x hip stiffness, point foot and 5 cm foot.

Each atlas is ``hopper atlas`` over speed 2..8 m/s (7 values) and the hip stiffness from a
quarter to four times the model's own (5 values, log), with the coarse scan, into
``OUT/<model>_r<radius>/`` (resumable: rerun to finish). The summary table (Markdown, also
written to ``OUT/summary.md``) gives per atlas the cells with a passive cycle, those whose cycle
needs no pulling ground, the speed and stiffness ranges of the cycles, the smallest spectral
radius and the special points found; ``OUT/summary.json`` holds the same numbers with where and
when they were made (the documentation's atlas page is generated from it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pyarrow.parquet as pq
from provenance import provenance, write_json

import hopper_pin as hp
from hopper_pin.cli.command import main as hopper

MODELS = ("chls", "chcs", "utls", "utcs", "utes")
SPEEDS = "2:8:7"
"""The speed axis (m/s): START:STOP:COUNT."""
STIFFNESS_SPAN, STIFFNESS_COUNT = 4.0, 5
"""The hip stiffness axis: from the model's own divided by the span to it times the span, log."""


def run_one(model: str, radius: float, out: Path, workers: int, speeds: str = SPEEDS,
            count: int = STIFFNESS_COUNT) -> Path:  # fmt: skip
    k = float(hp.load(model).value("hip.stiffness"))
    folder = out / f"{model}_r{radius:g}"
    code = hopper([
        "atlas", "--model", model, "--set", f"foot.radius={radius}",
        "--grid", f"speed={speeds}",
        "--grid", f"hip.stiffness={k / STIFFNESS_SPAN:g}:{k * STIFFNESS_SPAN:g}:{count}:log",
        "--scan", "coarse", "--workers", str(workers), "--out", str(folder), "--quiet",
    ])  # fmt: skip
    if code != 0:
        raise SystemExit(f"atlas {model} r={radius}: exit status {code}")
    return folder


def summary(model: str, radius: float, folder: Path) -> dict:
    """One atlas in numbers: the cells with a passive cycle, those whose ground never pulls, the
    speeds and stiffnesses of the cycles, the smallest spectral radius, the special points."""
    rows = pq.read_table(folder / "atlas.parquet").to_pylist()
    cycles = [r for r in rows if r["kind"] == "cell" and r["passive"]]
    cells = {(r["speed"], r["hip.stiffness"]) for r in cycles}
    pushing = {
        (r["speed"], r["hip.stiffness"]) for r in cycles if r["min_grf_z"] is not None and r["min_grf_z"] >= 0
    }
    total = {(r["speed"], r["hip.stiffness"]) for r in rows if r["kind"] in ("cell", "empty")}
    return {
        "model": model,
        "foot_radius": radius,
        "cells": len(total),
        "cells_with_cycle": len(cells),
        "cells_pushing": len(pushing),
        "speeds": sorted({c[0] for c in cells}),
        "stiffnesses": sorted({c[1] for c in cells}),
        "smallest_spectral_radius": min((r["mu0_abs"] for r in cycles), default=None),
        "special": sorted({r["label"] for r in rows if r["kind"] == "special" and r["label"] != "EP"}),
    }


def line(entry: dict) -> str:
    """The summary table's row of one atlas."""
    if entry["speeds"]:
        s, k = entry["speeds"], entry["stiffnesses"]
        spans = f"{s[0]:g}-{s[-1]:g} | {k[0]:.4g}-{k[-1]:.4g} | {entry['smallest_spectral_radius']:.3g}"
    else:
        spans = "- | - | -"
    return (
        f"| {entry['model']} | {entry['foot_radius']:g} | {entry['cells_with_cycle']} of {entry['cells']} | "
        f"{entry['cells_pushing']} | {spans} | {', '.join(entry['special']) or '-'} |"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="atlases", help="output folder (default ./atlases)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--radii", default="0,0.05", help="foot radii, comma-separated (default 0,0.05)")
    p.add_argument("--speeds", default=SPEEDS, help="the speed axis, m/s (default %(default)s)")
    p.add_argument(
        "--stiffness-count", type=int, default=STIFFNESS_COUNT, help="values of the stiffness axis"
    )
    args = p.parse_args(argv)
    out = Path(args.out)
    atlases = []
    lines = [
        "| model | foot r (m) | cells with a passive cycle | of them, ground never pulls | speeds (m/s) "
        "| hip stiffness | smallest spectral radius | special points |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for model in args.models.split(","):
        for radius in map(float, args.radii.split(",")):
            folder = run_one(model, radius, out, args.workers, args.speeds, args.stiffness_count)
            atlases.append(summary(model, radius, folder))
            lines.append(line(atlases[-1]))
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    (out / "summary.md").write_text(text)
    settings = {"speeds": args.speeds, "stiffness_span": STIFFNESS_SPAN, "stiffness_count": args.stiffness_count,
                "scan": "coarse", "workers": args.workers}  # fmt: skip
    payload = {"provenance": provenance("atlas_paper.py", argv), "settings": settings, "atlases": atlases}
    write_json(out / "summary.json", payload)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The paper's range claims by continuation: the speed branch of every model from 5 m/s in both
directions (both feet), and the UTLS branch in hip stiffness over 1..100 Nm/rad.

Writes ``OUT/continuation.md`` (one row per branch: the range covered, the special points and why
each end is an end), ``OUT/continuation.json`` (the same per branch, with each point's parameter,
apex height, passive verdict, minimum vertical ground force and label, and where and when it was
made: the documentation's range-claims page is generated from it) and the branch tables
``OUT/<model>_r<radius>_<parameter>/branch.csv``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from provenance import provenance, write_json

import hopper_pin as hp
from hopper_pin.continuation import GaitBranch, both_ways, branch_rows

ROOT = Path(__file__).resolve().parent.parent
POINT_KEYS = ("value", "z", "passive", "speed_mismatch", "min_grf_z", "energy_change", "label")
"""What the JSON keeps of each branch point (the CSV beside it has every column)."""
BOUNDS = {"speed": (0.5, 12.0), "hip.stiffness": (1.0, 100.0)}
"""Where each parameter's branches stop (m/s, Nm/rad)."""
START_SPEED, DS, DS_MAX = 5.0, 0.1, 0.5
"""The branches start from the gait at this speed (m/s), with this first and largest step."""


def run(name: str, radius: float, parameter: str, bounds: tuple[float, float], max_points: int) -> dict:
    hopper = hp.load(name, overrides={"foot.radius": radius})
    start = hp.find_gait(hopper, START_SPEED, analysis="fixed_point")
    row = {"model": name, "foot_radius": radius, "parameter": parameter}
    if not start.success:
        return row | {"summary": f"no passive cycle at {START_SPEED:g} m/s ({start.status})"}
    problem = GaitBranch(hopper, parameter)
    branch = both_ways(
        problem, problem.start(start.x), ds=DS, ds_max=DS_MAX, max_points=max_points, bounds=bounds
    )
    rows = branch_rows(problem, branch)
    values = [r["value"] for r in rows]
    labelled = [{"label": r["label"], "value": r["value"]} for r in rows if r["label"] and r["label"] != "EP"]
    special = [f"{r['label']} {r['value']:.6g}" for r in labelled]
    passive = [r["value"] for r in rows if r["passive"]]
    row.update(
        low=min(values),
        high=max(values),
        passive=f"{min(passive):.5g}-{max(passive):.5g}" if passive else "none",
        special=", ".join(special) or "-",
        ends=branch.message,
        rows=rows,
        special_points=labelled,
        points=[{k: r[k] for k in POINT_KEYS} for r in rows],
    )
    return row


def summary(row: dict) -> dict:
    """A branch's entry in ``continuation.json``: the row without its full table."""
    return {k: v for k, v in row.items() if k != "rows"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "out" / "continuation"))
    p.add_argument("--models", nargs="+", default=["chls", "chcs", "utls", "utcs", "utes"])
    p.add_argument("--radii", nargs="+", type=float, default=[0.0, 0.05])
    p.add_argument("--max-points", type=int, default=60)
    args = p.parse_args(argv)
    out = Path(args.out)
    jobs = [(m, r, "speed", BOUNDS["speed"]) for m in args.models for r in args.radii]
    if "utls" in args.models:
        jobs += [("utls", r, "hip.stiffness", BOUNDS["hip.stiffness"]) for r in args.radii]
    lines = [
        "| model | foot r (m) | parameter | from | to | passive (mismatch <= 1e-3 m/s) | special points | why the ends |",
        "|---|---|---|---|---|---|---|---|",
    ]
    branches = []
    for name, radius, parameter, bounds in jobs:
        row = run(name, radius, parameter, bounds, args.max_points)
        branches.append(summary(row))
        if "rows" not in row:
            lines.append(f"| {name} | {radius:g} | {parameter} | - | - | - | - | {row['summary']} |")
            print(lines[-1], flush=True)
            continue
        folder = out / f"{name}_r{radius:g}_{parameter}"
        folder.mkdir(parents=True, exist_ok=True)
        with (folder / "branch.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in row["rows"] for k in r)))
            writer.writeheader()
            writer.writerows(row["rows"])
        lines.append(
            f"| {name} | {radius:g} | {parameter} | {row['low']:.5g} | {row['high']:.5g} | {row['passive']} | {row['special']} "
            f"| {row['ends']} |"
        )
        print(lines[-1], flush=True)
    out.mkdir(parents=True, exist_ok=True)
    (out / "continuation.md").write_text("\n".join(lines) + "\n")
    settings = {"bounds": BOUNDS, "max_points": args.max_points, "start_speed": START_SPEED, "ds": DS,
                "ds_max": DS_MAX}  # fmt: skip
    payload = {
        "provenance": provenance("continue_paper.py", argv),
        "settings": settings,
        "branches": branches,
    }
    write_json(out / "continuation.json", payload)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

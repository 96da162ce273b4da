#!/usr/bin/env python3
"""Reproduce the paper's Tables II and III for every model, point foot and 5 cm foot.

Writes ``out/reproduction.json`` (the rows, the paper's numbers beside them and where and when they
were made: the documentation's reproduction page is generated from it) and ``out/reproduction.md`` (a Markdown table with the paper's
numbers beside ours, then the tables given with ``--beyond``: the continuation, atlas and
stabilization summaries of the scripts beside this one). ``--models chls`` limits the run; ``--radii 0.05`` likewise.
Starts: the paper's Table II state for the 5 cm foot (UTES's theta, phi read as 3.34e-06,
3.32e-06), the model's stored guess for the point foot, else the scan.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from provenance import provenance, write_json

import hopper_pin as hp
from hopper_pin.model.paper_tables import ENERGY_CHANGE, STEPS_BEFORE_FAILURE, TABLE_I, TABLE_II, TABLE_III
from hopper_pin.viz import grf_in_com_frame

ROOT = Path(__file__).resolve().parent.parent


def start_for(name: str, radius: float) -> np.ndarray | None:
    if radius > 0 and name in TABLE_II:
        full = np.array(TABLE_II[name], dtype=float)
        if name == "utes":
            full[2], full[3] = 3.34e-06, 3.32e-06
        return hp.load(name).layout.section(full)
    return None


def run(name: str, radius: float) -> dict:
    hopper = hp.load(name, overrides={"foot.radius": radius})
    result = hp.find_gait(hopper, 5.0, guess=start_for(name, radius))
    row = {"model": name, "foot_radius": radius, "success": result.success, "message": result.message}
    if result.success:
        fp = result.best
        row.update(
            z=fp.apex[0],
            thetadot=fp.apex[4],
            phidot=fp.apex[5],
            theta=fp.apex[1],
            phi=fp.apex[2],
            eigenvalues=[complex(v) for v in fp.eigen.values],
            energy_index=fp.eigen.energy_index,
            energy_change=fp.measures.energy_change,
            impact_loss=fp.measures.impact_loss,
            liftoff_loss=fp.measures.liftoff_loss,
            min_grf_z=fp.measures.min_grf_z,
            steps=fp.steps_survived,
            fall=fp.fall_reason,
            n_fixed_points=len(result.fixed_points),
        )
        dyn = hp.PinocchioDynamics(hopper)
        vpp = grf_in_com_frame(hp.simulate(dyn, result.x, 1, record=True), dyn).vpp
        row.update(vpp_x=float(vpp[0]), vpp_z=float(vpp[1]))
    return row


def _eig(v: complex) -> str:
    return f"{v.real:.4g}" if abs(v.imag) < 1e-12 else f"{v.real:.3g}{v.imag:+.2g}j"


def markdown(rows: list[dict]) -> str:
    head = "| model | foot r (m) | z | thetadot | phidot | leading eigenvalues | energy eigenvalue | dE per cycle (J) | min f_z (N) | steps, fall |"
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        name = r["model"]
        if name in TABLE_II and r["foot_radius"] > 0:
            t2, t3 = TABLE_II[name], TABLE_III[name]
            lines.append(
                f"| {name} paper | (0.05) | {t2[1]:.3g} | {t2[7]:.3g} | {t2[8]:.3g} | {t3[0]:.4g}, {t3[1]:.4g} | {t3[2]:.3g} "
                f"| {ENERGY_CHANGE[name]} | - | {STEPS_BEFORE_FAILURE[name]} |"
            )
        if not r["success"]:
            lines.append(f"| {name} | {r['foot_radius']:g} | no fixed point: {r['message']} |||||||| ")
            continue
        ev = r["eigenvalues"]
        lines.append(
            f"| {name} | {r['foot_radius']:g} | {r['z']:.4g} | {r['thetadot']:.4g} | {r['phidot']:.4g} "
            f"| {_eig(ev[0])}, {_eig(ev[1])} | {_eig(ev[r['energy_index']])} | {r['energy_change']:.2e} "
            f"| {r['min_grf_z']:.3g} | {r['steps']}, {r['fall']} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", nargs="+", default=list(TABLE_I), choices=list(TABLE_I))
    p.add_argument("--radii", nargs="+", type=float, default=[0.0, 0.05])
    p.add_argument("--out", default=str(ROOT / "out"))
    p.add_argument(
        "--beyond",
        nargs="*",
        default=[],
        metavar="FILE",
        help="Markdown tables to append (continue_paper.py's continuation.md, atlas_paper.py's "
        "summary.md, stabilize_paper.py's stabilize.md), each under its file's name",
    )
    args = p.parse_args(argv)
    rows = [run(m, r) for m in args.models for r in args.radii]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    serial = [
        {k: ([[v.real, v.imag] for v in val] if k == "eigenvalues" else val) for k, val in r.items()}
        for r in rows
    ]
    paper = {
        name: {"table_ii": TABLE_II[name], "table_iii": TABLE_III[name], "energy_change": ENERGY_CHANGE[name],
               "steps": STEPS_BEFORE_FAILURE[name]}
        for name in args.models if name in TABLE_II
    }  # fmt: skip
    payload = {"provenance": provenance("reproduce_paper.py", argv), "paper": paper, "rows": serial}
    write_json(out / "reproduction.json", payload)
    table = markdown(rows)
    for extra in map(Path, args.beyond):
        table += f"\n## Beyond the paper: {extra.parent.name}/{extra.name}\n\n{extra.read_text()}"
    (out / "reproduction.md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())

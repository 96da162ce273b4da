#!/usr/bin/env python3
"""Passive, LQR, MPC and deadbeat on the paper's five models, point foot and 5 cm foot, at 5 m/s.

Per model and controller: the closed-loop spectral radius (passive: the open-loop one without the
energy multiplier; MPC: that of its linearization, LQR with its input weight), the seeds that
survive all hops with 1 cm and 2 cm of ground-height noise and the mean hops survived, the
largest single step down and up recovered, the basin fraction and the RMS input change per hop
(1 cm noise). ``--models``, ``--radii`` and ``--controllers`` choose the rows. Inputs
(``--inputs``): by default those of ``hopper stabilize`` (hip.rest and leg.rest at apex, hip.rest
at touchdown, leg.rest at the bottom of the stance), with its default bounds and weights. Runs on
the compiled core where it imports. Writes a Markdown table to stdout and ``OUT/stabilize.md``.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import hopper_pin as hp
from hopper_pin.control import (
    StepInputs,
    basin,
    default_bounds,
    design,
    ground_profile,
    largest_step,
    linearized,
    passive_loop,
    run_closed_loop,
)
from hopper_pin.errors import InputError
from hopper_pin.settings import DEFAULT_INPUTS

MODELS = ("chls", "chcs", "utls", "utcs", "utes")


def row(model: str, radius: float, kind: str, seeds: int, hops: tuple[int, int], robustness: bool,
        names: tuple[str, ...] = DEFAULT_INPUTS) -> str:  # fmt: skip
    hopper = hp.load(model, overrides={"foot.radius": radius})
    gait = hp.find_gait(hopper, 5.0, analysis="stability")
    head = f"| {model} | {radius:g} | {kind} |"
    if not gait.fixed_points or gait.best.eigen is None:
        return head + " no fixed point at 5 m/s | | | | | | |"
    inputs = StepInputs.parse(hopper, names, default_bounds(hopper, names))
    try:
        if kind == "passive":
            lin, K = passive_loop(hopper, gait.x, inputs)
            e = gait.best.eigen
            rho = float(np.abs(np.delete(e.values, e.energy_index)).max())
        else:
            lin = linearized(hopper, gait.x, names)
            d = design(lin, kind)
            K, rho = d.law, d.spectral_radius
    except InputError as exc:
        return head + f" {exc} | | | | | | |"
    cells = [f"{rho:.3g}"]
    effort = []
    for noise, n in zip((0.01, 0.02), hops):
        if n == 0:
            cells.append("-")
            continue
        runs = [run_closed_loop(hopper, lin, K, ground_profile(n, noise, seed=s)) for s in range(seeds)]
        whole = sum(r.fall is None for r in runs)
        cells.append(f"{whole}/{seeds} (mean {np.mean([r.survived for r in runs]):.0f})")
        if noise == 0.01:
            effort = [r.rms_input for r in runs]
    if robustness and kind != "passive":
        cells += [f"{largest_step(hopper, lin, K):.3g}", f"{largest_step(hopper, lin, K, up=True):.3g}",
                  f"{basin(hopper, lin, K):.2f}"]  # fmt: skip
    else:
        cells += ["-", "-", "-"]
    cells.append(f"{np.mean(effort):.2g}")
    return head + " " + " | ".join(cells) + " |"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="stabilize")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--hops", type=int, default=1000, help="hops per run with 1 cm of noise (default 1000)")
    p.add_argument(
        "--hops2", type=int, default=200, help="hops per run with 2 cm of noise (default 200; 0: none)"
    )
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--radii", default="0,0.05", help="foot radii, m (default 0,0.05)")
    p.add_argument("--controllers", default="passive,lqr,mpc,deadbeat")
    p.add_argument("--no-robustness", action="store_true")
    p.add_argument("--inputs", default=",".join(DEFAULT_INPUTS), help="comma-separated (default %(default)s)")
    args = p.parse_args()
    hops = (args.hops, args.hops2)
    names = tuple(args.inputs.split(","))
    jobs = [(m, float(r), k, args.seeds, hops, not args.no_robustness, names) for m in args.models.split(",")
            for r in args.radii.split(",") for k in args.controllers.split(",")]  # fmt: skip
    lines = [
        f"| model | foot r (m) | controller | spectral radius | 1 cm noise: seeds surviving {hops[0]} hops "
        f"(mean hops) | 2 cm noise: {hops[1]} hops | largest step down (m) | largest step up (m) | basin fraction "
        "| RMS input per hop |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    with ProcessPoolExecutor(args.workers) as pool:
        for line in pool.map(row, *zip(*jobs)):
            print(line, flush=True)
            lines.append(line)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stabilize.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

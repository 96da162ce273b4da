#!/usr/bin/env python3
"""Passive, LQR, MPC and deadbeat on the paper's five models, point foot and 5 cm foot, at 5 m/s.

Per model and controller: the closed-loop spectral radius (passive: the open-loop one without the
energy multiplier; MPC: that of its linearization, LQR with its input weight), the seeds that
survive all hops with 1 cm and 2 cm of ground-height noise and the mean hops survived, the
largest single step down and up recovered, the basin fraction and the RMS input change per hop
(1 cm noise). ``--models``, ``--radii`` and ``--controllers`` choose the rows. Inputs
(``--inputs``): by default those of ``hopper stabilize`` (hip.rest and leg.rest at apex, hip.rest
at touchdown, leg.rest at the bottom of the stance), with its default bounds and weights. Runs on
the compiled core where it imports. Writes a Markdown table to stdout and ``OUT/stabilize.md``, and
the same numbers with where and when they were made to ``OUT/stabilize.json`` (the documentation's
stabilization page is generated from it).
"""

from __future__ import annotations

import argparse
import inspect
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from provenance import provenance, write_json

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
    recovers,
    run_closed_loop,
)
from hopper_pin.errors import InputError
from hopper_pin.settings import BACKENDS, DEFAULT_INPUTS

MODELS = ("chls", "chcs", "utls", "utcs", "utes")
SPEED = 5.0
"""The gaits' speed (m/s)."""
NOISES = (0.01, 0.02)
"""The ground-height noises (m, standard deviation): ``--hops`` hops on the first, ``--hops2`` on the second."""


def row(model: str, radius: float, kind: str, seeds: int, hops: tuple[int, int], robustness: bool,
        names: tuple[str, ...] = DEFAULT_INPUTS, backend: str | None = None) -> dict:  # fmt: skip
    """One model, foot and controller in numbers (``note`` instead where there is no row)."""
    hopper = hp.load(model, overrides={"foot.radius": radius})
    gait = hp.find_gait(hopper, SPEED, analysis="stability", backend=backend)
    entry = {"model": model, "foot_radius": radius, "controller": kind}
    if not gait.fixed_points or gait.best.eigen is None:
        return entry | {"note": f"no fixed point at {SPEED:g} m/s"}
    inputs = StepInputs.parse(hopper, names, default_bounds(hopper, names))
    try:
        if kind == "passive":
            lin, K = passive_loop(hopper, gait.x, inputs)
            e = gait.best.eigen
            rho = float(np.abs(np.delete(e.values, e.energy_index)).max())
        else:
            lin = linearized(hopper, gait.x, names, backend=backend)
            d = design(lin, kind)
            K, rho = d.law, d.spectral_radius
    except InputError as exc:
        return entry | {"note": str(exc)}
    entry["spectral_radius"] = rho
    for noise, n in zip(NOISES, hops):
        key = f"noise_{noise:g}"
        if n == 0:
            entry[key] = None
            continue
        runs = [
            run_closed_loop(hopper, lin, K, ground_profile(n, noise, seed=s), backend=backend)
            for s in range(seeds)
        ]
        entry[key] = {"hops": n, "seeds": seeds, "whole": sum(r.fall is None for r in runs),
                      "mean_hops": float(np.mean([r.survived for r in runs]))}  # fmt: skip
        if noise == NOISES[0]:
            entry["rms_input"] = float(np.mean([r.rms_input for r in runs]))
    if robustness and kind != "passive":
        entry.update(step_down=largest_step(hopper, lin, K, backend=backend),
                     step_up=largest_step(hopper, lin, K, up=True, backend=backend),
                     basin=basin(hopper, lin, K, backend=backend))  # fmt: skip
    return entry


def _defaults(function) -> dict:
    """The numeric defaults of ``function``'s parameters (what the table's robustness columns used)."""
    return {
        name: p.default
        for name, p in inspect.signature(function).parameters.items()
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
    }


def line(entry: dict) -> str:
    """The Markdown table's row of one entry."""
    head = f"| {entry['model']} | {entry['foot_radius']:g} | {entry['controller']} |"
    if "note" in entry:
        return head + f" {entry['note']} | | | | | | |"
    cells = [f"{entry['spectral_radius']:.3g}"]
    for noise in NOISES:
        runs = entry[f"noise_{noise:g}"]
        cells.append(
            "-" if runs is None else f"{runs['whole']}/{runs['seeds']} (mean {runs['mean_hops']:.0f})"
        )
    if "basin" in entry:
        cells += [f"{entry['step_down']:.3g}", f"{entry['step_up']:.3g}", f"{entry['basin']:.2f}"]
    else:
        cells += ["-", "-", "-"]
    cells.append(f"{entry['rms_input']:.2g}")
    return head + " " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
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
    p.add_argument("--backend", choices=BACKENDS, default="auto", help="the engine (default auto)")
    args = p.parse_args(argv)
    hops = (args.hops, args.hops2)
    names = tuple(args.inputs.split(","))
    jobs = [(m, float(r), k, args.seeds, hops, not args.no_robustness, names, args.backend) for m in args.models.split(",")
            for r in args.radii.split(",") for k in args.controllers.split(",")]  # fmt: skip
    lines = [
        f"| model | foot r (m) | controller | spectral radius | 1 cm noise: seeds surviving {hops[0]} hops "
        f"(mean hops) | 2 cm noise: {hops[1]} hops | largest step down (m) | largest step up (m) | basin fraction "
        "| RMS input per hop |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    entries = []
    with ProcessPoolExecutor(args.workers) as pool:
        for entry in pool.map(row, *zip(*jobs)):
            entries.append(entry)
            lines.append(line(entry))
            print(lines[-1], flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stabilize.md").write_text("\n".join(lines) + "\n")
    settings = {"speed": SPEED, "inputs": names, "noises": NOISES, "seeds": args.seeds, "hops": hops, "backend": args.backend,
                "robustness": not args.no_robustness, "largest_step": _defaults(largest_step),
                "basin": _defaults(basin), "recovers": _defaults(recovers), "ground_profile": _defaults(ground_profile)}  # fmt: skip
    payload = {"provenance": provenance("stabilize_paper.py", argv), "settings": settings, "rows": entries}
    write_json(out / "stabilize.json", payload)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

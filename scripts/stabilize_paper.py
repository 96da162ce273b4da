#!/usr/bin/env python3
"""Passive, LQR, MPC and deadbeat on the paper's five models, point foot and 5 cm foot, at 5 m/s.

Per model and controller: the closed-loop spectral radius (passive: the open-loop one without the
energy multiplier; MPC: that of its linearization, LQR with its input weight), the seeds that
survive all hops with 1 cm and 2 cm of ground-height noise and the mean hops survived, how the
runs that fell ended, the share of hops that needed a pulling ground, the energy the inputs put in
per hop (net and gross) and each input's RMS change, under the toolkit's defaults (unilateral
contact, no preview) and beside them under the earlier study's conditions (bilateral contact, a
controller that sees the coming ground); the largest single step down and up recovered and the
basin fraction under the defaults. ``--models``, ``--radii`` and ``--controllers`` choose the rows. Inputs
(``--inputs``): by default those of ``hopper stabilize`` (hip.rest and leg.rest at apex, hip.rest
at touchdown, leg.rest at the bottom of the stance), with its default bounds and weights. Runs on
the compiled core where it imports. Writes a line per row to stdout and ``OUT/stabilize.txt``, and
the numbers with where and when they were made to ``OUT/stabilize.json`` (the documentation's
stabilization page is generated from it).
"""

from __future__ import annotations

import argparse
import inspect
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from provenance import provenance, write_json

import hopper_pin as hp
from hopper_pin.control import (
    LoopConditions,
    StepInputs,
    basin,
    cycle_start_force,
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


CONDITIONS = {"honest": LoopConditions(), "paper": LoopConditions("bilateral", preview=True)}
"""The runs of each row: the toolkit's defaults (unilateral contact, the apex measured from the last
touchdown's ground) and, beside them, the conditions of the study before them (a ground that may
pull, a controller that sees the coming ground)."""


def _runs(hopper, lin, K, n: int, noise: float, seeds: int, conditions: LoopConditions, backend) -> dict:
    """``seeds`` runs of ``n`` hops over ``noise`` (m) under ``conditions``, in numbers."""
    runs = [
        run_closed_loop(
            hopper, lin, K, ground_profile(n, noise, seed=s), backend=backend, conditions=conditions
        )
        for s in range(seeds)
    ]
    ends = Counter((r.fall or "").split(" at hop")[0].split(" (")[0] for r in runs if r.fall)
    survived = sum(r.survived for r in runs)
    return {
        "hops": n, "seeds": seeds, "whole": sum(r.fall is None for r in runs),
        "mean_hops": float(np.mean([r.survived for r in runs])), "falls": dict(ends),
        "pulling_share": sum(r.pulling_hops for r in runs) / survived if survived else None,
        "net_per_hop": sum(r.injected_per_hop * r.survived for r in runs) / survived if survived else None,
        "gross_per_hop": sum(r.gross_per_hop * r.survived for r in runs) / survived if survived else None,
        "largest_energy_residual": max((float(np.abs(r.energy_residual).max()) for r in runs if r.survived),
                                       default=None),
        "rms_input": {a.name: float(np.sqrt(np.mean([b.rms_change**2 for r in runs for b in r.accounts
                                                     if b.name == a.name]))) for a in runs[0].accounts},
    }  # fmt: skip


def row(model: str, radius: float, kind: str, seeds: int, hops: tuple[int, int], robustness: bool,
        names: tuple[str, ...] = DEFAULT_INPUTS, backend: str | None = None) -> dict:  # fmt: skip
    """One model, foot and controller in numbers (``note`` instead where there is no row): its runs
    under each of :data:`CONDITIONS`, the robustness under the honest ones."""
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
    entry["cycle_start_grf_z"] = cycle_start_force(hopper, lin, K, backend=backend)
    entry["units"] = {name: hopper.units[name.split("@")[0]] for name in names}
    for label, conditions in CONDITIONS.items():
        for noise, n in zip(NOISES, hops):
            key = f"{label}_noise_{noise:g}"
            entry[key] = None if n == 0 else _runs(hopper, lin, K, n, noise, seeds, conditions, backend)
    honest = CONDITIONS["honest"]
    if robustness and kind != "passive":
        entry.update(step_down=largest_step(hopper, lin, K, backend=backend, conditions=honest),
                     step_up=largest_step(hopper, lin, K, up=True, backend=backend, conditions=honest),
                     basin=basin(hopper, lin, K, backend=backend, conditions=honest))  # fmt: skip
    return entry


def _defaults(function) -> dict:
    """The numeric defaults of ``function``'s parameters (what the table's robustness columns used)."""
    return {
        name: p.default
        for name, p in inspect.signature(function).parameters.items()
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool)
    }


def line(entry: dict) -> str:
    """A short line of one entry for the progress output (the page is made by docs/generate.py)."""
    head = f"{entry['model']} r={entry['foot_radius']:g} {entry['controller']}:"
    if "note" in entry:
        return f"{head} {entry['note']}"
    cells = []
    for label in CONDITIONS:
        runs = entry[f"{label}_noise_{NOISES[0]:g}"]
        cells.append(
            f"{label} {runs['whole']}/{runs['seeds']} (mean {runs['mean_hops']:.0f}) {runs['falls']}"
        )
    return f"{head} rho {entry['spectral_radius']:.3g}; " + "; ".join(cells)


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
    lines, entries = [], []
    with ProcessPoolExecutor(args.workers) as pool:
        for entry in pool.map(row, *zip(*jobs)):
            entries.append(entry)
            lines.append(line(entry))
            print(lines[-1], flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stabilize.txt").write_text("\n".join(lines) + "\n")
    settings = {"speed": SPEED, "inputs": names,
                "conditions": {k: {"contact": c.contact, "preview": c.preview} for k, c in CONDITIONS.items()}, "noises": NOISES, "seeds": args.seeds, "hops": hops, "backend": args.backend,
                "robustness": not args.no_robustness, "largest_step": _defaults(largest_step),
                "basin": _defaults(basin), "recovers": _defaults(recovers), "ground_profile": _defaults(ground_profile)}  # fmt: skip
    payload = {"provenance": provenance("stabilize_paper.py", argv), "settings": settings, "rows": entries}
    write_json(out / "stabilize.json", payload)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The input weight's sweep behind ``mpc``'s default (README, "Step-to-step feedback"): at 5 m/s
with the inputs ``--inputs`` (default those of ``hopper stabilize``), hops survived over 1 cm of
ground-height noise (``--seeds`` seeds of ``--hops`` hops) and, with ``--hops2``, over 2 cm,
under each law of ``--laws`` for each input weight ``R = r I`` (``Q = I``), with the inputs
unbounded and with the default bounds of ``hopper stabilize`` (``--bounds``), on each model of
``--models`` and foot radius of ``--radii``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import hopper_pin as hp
from hopper_pin.control import default_bounds, design, ground_profile, linearized, run_closed_loop
from hopper_pin.settings import DEFAULT_INPUTS


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default="utcs")
    p.add_argument("--radii", default="0", help="foot radii, m (default 0)")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--hops", type=int, default=1000, help="hops per run with 1 cm of noise (default 1000)")
    p.add_argument("--hops2", type=int, default=0, help="hops per run with 2 cm of noise (default 0: none)")
    p.add_argument("--weights", default="0.1,10,100,1000,10000")
    p.add_argument("--laws", default="lqr,mpc")
    p.add_argument("--bounds", default="none,default")
    p.add_argument("--inputs", default=",".join(DEFAULT_INPUTS), help="comma-separated (default %(default)s)")
    args = p.parse_args()
    names = tuple(args.inputs.split(","))
    seeds = f"seeds 0-{args.seeds - 1}"
    print(f"| model | foot r (m) | bounds | law | r | 1 cm: hops survived of {args.hops}, {seeds} |"
          + (f" 2 cm: of {args.hops2} |" if args.hops2 else ""))  # fmt: skip
    print("|---|---|---|---|---|---|" + ("---|" if args.hops2 else ""))
    for model in args.models.split(","):
        for radius in (float(r) for r in args.radii.split(",")):
            hopper = hp.load(model, overrides={"foot.radius": radius})
            gait = hp.find_gait(hopper, 5.0, analysis="fixed_point")
            if not gait.fixed_points:
                print(f"| {model} | {radius:g} | no fixed point at 5 m/s | | | |", flush=True)
                continue
            for bounds in args.bounds.split(","):
                limits = (
                    default_bounds(hopper, names)
                    if bounds == "default"
                    else {n: (-np.inf, np.inf) for n in names}
                )
                lin = linearized(hopper, gait.x, names, limits)
                for kind in args.laws.split(","):
                    for r in (float(w) for w in args.weights.split(",")):
                        law = design(lin, kind, R=r * np.eye(len(names))).law
                        cells = []
                        for noise, hops in ((0.01, args.hops), (0.02, args.hops2)):
                            if hops:
                                runs = [
                                    run_closed_loop(hopper, lin, law, ground_profile(hops, noise, seed=s))
                                    for s in range(args.seeds)
                                ]
                                cells.append(", ".join(str(run.survived) for run in runs))
                        print(
                            f"| {model} | {radius:g} | {bounds} | {kind} | {r:g} | {' | '.join(cells)} |",
                            flush=True,
                        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The input weight's sweep behind ``mpc``'s default (README, "Step-to-step feedback"): UTCS at
5 m/s with the default inputs (``--inputs``), hops survived over 1 cm of ground-height noise (``--seeds`` seeds
of ``--hops`` hops) under LQR and under the predictive law for each input weight ``R = r I``
(``Q = I``), with the inputs unbounded and with the default bounds of ``hopper stabilize``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import hopper_pin as hp
from hopper_pin.stabilize import (
    DEFAULT_INPUTS,
    default_bounds,
    design,
    ground_profile,
    linearized,
    run_closed_loop,
)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="utcs")
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--hops", type=int, default=1000)
    p.add_argument("--weights", default="0.1,10,100,1000,10000")
    p.add_argument("--inputs", default=",".join(DEFAULT_INPUTS), help="comma-separated (default %(default)s)")
    args = p.parse_args()
    names = tuple(args.inputs.split(","))
    hopper = hp.load(args.model)
    x = hp.find_gait(hopper, 5.0, analysis="fixed_point").x
    print(f"| bounds | law | r | hops survived of {args.hops}, seeds 0-{args.seeds - 1} |")
    print("|---|---|---|---|")
    for bounded in (False, True):
        limits = default_bounds(hopper, names) if bounded else {n: (-np.inf, np.inf) for n in names}
        lin = linearized(hopper, x, names, limits)
        inputs = lin.inputs
        for kind in ("lqr", "mpc"):
            for r in (float(w) for w in args.weights.split(",")):
                law = design(lin, kind, R=r * np.eye(len(inputs.names))).law
                runs = [
                    run_closed_loop(hopper, lin, law, ground_profile(args.hops, 0.01, seed=s))
                    for s in range(args.seeds)
                ]
                print(
                    f"| {'default' if bounded else 'none'} | {kind} | {r:g} | {', '.join(str(r.survived) for r in runs)} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Regenerate robots/{chls,chcs,utls,utcs,utes}.urdf from robots/hopper.urdf.xacro.

Parameters: the paper's Table I (hopper_pin.model.paper_tables.TABLE_I); stored guesses: STORED_GUESSES
below. ``--check`` exits 1 (naming the files) when the checked-in files differ from the xacro.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import xacro

from hopper_pin.model.paper_tables import TABLE_I

ROOT = Path(__file__).resolve().parent.parent

# Initial guesses for hopper-find-gait, z,theta,phi,xdot,thetadot,phidot at 5 m/s: fixed points
# of the point-foot models found by `hopper-find-gait` (scan + Newton), rounded to 4 digits.
# They are starting points only; the search converges from them to the model's own cycle.
STORED_GUESSES = {
    "chls": "0.5597,0,0,5,-1.842,11.00",
    "chcs": "",  # none found for the point foot (README, "Results")
    "utls": "0.7969,0,0,5,-1.175,10.36",
    "utcs": "0.9025,0,0,5,-0.5567,7.206",
    "utes": "1.165,0,0,5,-0.4623,6.460",
}
# The same for the paper's 5 cm foot (foot.radius = 0.05), from the paper's Table II starts.
STORED_GUESSES_ROUND_FOOT = {
    "chls": "0.6371,0,0,5,-1.780,10.45",
    "chcs": "0.5793,0,0,5,-1.589,9.448",
    "utls": "0.8703,0,0,5,-1.198,9.947",
    "utcs": "0.9992,0,0,5,-0.5919,6.860",
    "utes": "1.244,0,0,5,-0.5404,6.398",
}


def render(name: str) -> str:
    """The URDF text of model ``name`` as xacro makes it (run from the repository root)."""
    args = dict(TABLE_I[name])
    if STORED_GUESSES[name]:
        args["guess"] = STORED_GUESSES[name]
    args["guess_round_foot"] = STORED_GUESSES_ROUND_FOOT[name]
    cwd = os.getcwd()
    try:
        os.chdir(ROOT)
        return xacro.process_file("robots/hopper.urdf.xacro", mappings=args).toprettyxml(indent="  ")
    finally:
        os.chdir(cwd)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="only compare; exit 1 if a file differs")
    args = p.parse_args()
    stale = []
    for name in TABLE_I:
        path = ROOT / "robots" / f"{name}.urdf"
        text = render(name)
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path.relative_to(ROOT)))
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print(
            f"out of date with robots/hopper.urdf.xacro: {', '.join(stale)}; run scripts/build_robots.py",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

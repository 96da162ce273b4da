#!/usr/bin/env python3
"""Check that the monodromy matrix is not integration noise: DP at several tolerances and steps.

At the CHLS cycle (or ``--model``), prints ``max|DP_a - DP_b| / max|DP|`` between the default
(fd_rtol 1e-10, eps 1e-6) and other integration tolerances and step sizes.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import hopper_pin as hp
from hopper_pin.dynamics import PinocchioDynamics
from hopper_pin.maps import monodromy


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default="chls")
    args = p.parse_args()
    hopper = hp.load(args.model)
    x = hp.find_gait(hopper, 5.0).best.apex
    dyn = PinocchioDynamics(hopper)
    ref = monodromy(dyn, x, 1e-6, 1e-10, 1e-12).matrix
    scale = np.abs(ref).max()
    for rtol, atol, eps in [
        (1e-8, 1e-10, 1e-6),
        (1e-12, 1e-13, 1e-6),
        (1e-13, 1e-14, 1e-6),
        (1e-10, 1e-12, 1e-5),
        (1e-10, 1e-12, 1e-7),
    ]:
        other = monodromy(dyn, x, eps, rtol, atol).matrix
        print(
            f"rtol {rtol:.0e} atol {atol:.0e} eps {eps:.0e}: max|dDP|/max|DP| = {np.abs(other - ref).max() / scale:.1e}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

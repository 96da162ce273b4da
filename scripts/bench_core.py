#!/usr/bin/env python3
"""The compiled core's own calls, without the Python types around them: one return map (rtol
1e-8) and one variational monodromy (rtol 1e-12) on generated code and on direct Pinocchio
calls, each the best over rounds spread across ``--seconds`` of wall time.

On a machine whose speed drifts (a shared virtual machine), the best over a long window is
steadier than the best of a few runs. Two versions compare fairly when they run at the same
time, one per core (``taskset -c 0 ...`` beside ``taskset -c 1 ...``), then swapped.
"""

from __future__ import annotations

import argparse
import time

import hopper_pin as hp
from hopper_pin.engine import CompiledDynamics, GeneratedDynamics, generated_unavailable, unavailable
from hopper_pin.gaits import GaitProblem, newton
from hopper_pin.hybrid import MAX_PHASE_EVALUATIONS, MAX_PHASE_TIME, collapsed_leg_length


def calls_of(core, x, leg_min: float):
    """The timed calls on one core: (name, call, calls per round)."""
    return (
        ("map", lambda: core.simulate(x, 1, 1e-8, 1e-10, MAX_PHASE_TIME, MAX_PHASE_EVALUATIONS, leg_min, 0.0), 10),
        ("variational", lambda: core.variational(
            x, 1, 1e-12, 1e-14, MAX_PHASE_TIME, MAX_PHASE_EVALUATIONS, leg_min, [], [], []
        ), 2),
    )  # fmt: skip


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=30.0, help="wall time to spread the rounds over")
    p.add_argument("--models", default="chls,utcs", help="comma-separated model names")
    args = p.parse_args()
    if unavailable():
        print(f"no compiled core: {unavailable()}")
        return 1
    tiers = [("direct", CompiledDynamics)]
    if not generated_unavailable():
        tiers.insert(0, ("generated", GeneratedDynamics))
    setups = []
    for name in args.models.split(","):
        hopper = hp.load(name)
        problem = GaitProblem(hopper, (("xdot", 5.0),), backend=CompiledDynamics, monodromy="variational")
        x = problem.apex(newton(problem, problem.unknowns(hopper.guess)).u)
        leg_min = collapsed_leg_length(hopper)
        for tier, backend in tiers:
            setups.append((f"{name} {tier}", calls_of(backend(hopper).core, x, leg_min)))
    best: dict[tuple[str, str], float] = {}
    end = time.perf_counter() + args.seconds
    while time.perf_counter() < end:
        for label, calls in setups:
            for what, call, n in calls:
                t0 = time.perf_counter()
                for _ in range(n):
                    call()
                seconds = (time.perf_counter() - t0) / n
                best[(label, what)] = min(best.get((label, what), seconds), seconds)
    for label, _ in setups:
        t_map, t_var = best[(label, "map")], best[(label, "variational")]
        print(
            f"{label:<16} map {t_map * 1e3:.3f} ms  variational {t_var * 1e3:.2f} ms  ({t_var / t_map:.1f} maps)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

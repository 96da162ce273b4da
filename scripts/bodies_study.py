#!/usr/bin/env python3
"""The example bodies with several feet against the literature: each gait from the file's stored
start (or the start named here), its multipliers, and the bifurcations the issue asks for, found
by continuation.

Writes ``OUT/bodies.json`` (every number of the documentation's page "Bodies with several feet",
with where and when it was made; ``docs/generate.py`` writes the page from it). ``--short`` runs
the continuations over a narrow bracket around the special points (for CI).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from bench import best_in_rounds
from provenance import provenance, write_json

import hopper_pin as hp
from hopper_pin.continuation import BodyBranch, body_branch_rows, continue_branch, label_footfall_changes
from hopper_pin.gaits import find_body_gait, search_start
from hopper_pin.hybrid import Section, Symmetry
from hopper_pin.maps import BodySection, StrideMap
from hopper_pin.model import load_body

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "robots" / "examples"


def gait_row(gait) -> dict:
    """What the page shows of a gait."""
    return {
        "success": gait.success,
        "section": gait.section,
        "feet_down": list(gait.mode),
        "symmetry": gait.symmetry,
        "fixed": list(gait.fixed),
        "state": dict(zip(gait.names, (float(v) for v in gait.x))),
        "multipliers": [[float(m.real), float(m.imag)] for m in gait.multipliers],
        "trivial": gait.trivial,
        "stable": gait.stable,
        "period": gait.period,
        "energy": gait.energy,
        "impact_loss": gait.impact_loss,
        "closure": gait.closure,
        "gait": gait.gait_name,
        "footfalls": gait.footfalls.sequence,
        "duty_factors": gait.footfalls.duty_factors,
        "parameters": dict(gait.parameters),
    }


def stored_gait(body, **changes):
    start = search_start(body, **changes)
    return find_body_gait(body, start.guess, section=start.section, mode=start.mode, fix=start.fix,
                          symmetry=start.symmetry)  # fmt: skip


SPECIAL = ("LP", "BP", "PD", "NS", "SC")
"""The labels of a branch's stability changes (a stretch of stable points ends at one)."""


def branch(
    body, gait, parameter: str, direction: float, bounds, ds: float, ds_max: float, points: int
) -> dict:
    """``gait`` of ``body`` followed through ``parameter``: its special points, how it ended and
    the stretches of stable points (their parameter's least and largest values, a special point
    next to a stretch's end its bound)."""
    fix = {n: v for n, v in zip(gait.names, gait.x) if n in gait.fixed}
    if "energy" in gait.fixed:
        fix["energy"] = gait.energy
    problem = BodyBranch(body, parameter, gait.section, frozenset(gait.mode), gait.symmetry, fix)
    b = continue_branch(problem, problem.start(gait.x), direction=direction, ds=ds, ds_min=ds * 1e-4, ds_max=ds_max,
                        max_points=points, bounds=bounds)  # fmt: skip
    rows = body_branch_rows(problem, label_footfall_changes(problem, b))
    special = [{"label": r["label"], "value": r["value"], "unstable": r["unstable"], "gait": r["gait"]}
               for r in rows if r["label"] and r["label"] != "EP"]  # fmt: skip
    stable, run, before = [], [], None
    for r in rows + [{"stable": False, "value": None, "label": ""}]:  # the stretches of stable points,
        if r["stable"]:  # each with the special point just before or after it where one bounds it
            if not run and before is not None and before["label"] in SPECIAL:
                run.append(before["value"])
            run.append(r["value"])
        elif run:
            if r["label"] in SPECIAL:
                run.append(r["value"])
            stable.append([min(run), max(run)])
            run = []
        before = r
    return {"parameter": parameter, "from": rows[0]["value"], "to": rows[-1]["value"], "points": len(rows),
            "special": special, "message": b.message, "stable": stable}  # fmt: skip


def compass(short: bool) -> dict:
    """The compass gait at 3 degrees, and its gait followed up the slope to the period doubling."""
    body = load_body(EXAMPLES / "compass_gait.urdf")
    gait = stored_gait(body)
    start_slope, bounds = (0.074, (0.07, 0.08)) if short else (body.slope, (0.0, 0.2))
    steep = body.with_parameters({"ground.slope": start_slope})
    pd = branch(steep, stored_gait(steep), "ground.slope", 1.0, bounds, 0.005, 0.02, 12 if short else 60)
    return {"gait": gait_row(gait), "slope": body.slope, "branch": pd}


def slip(short: bool) -> dict:
    """The SLIP biped: walking at 1.1 m/s and on the energy level 820 J, running with a 1 m apex,
    the walk on 820 J and the run at its 1 m apex followed through the legs' stiffness."""
    body = load_body(EXAMPLES / "slip_biped.urdf")
    walk = stored_gait(body)
    level = find_body_gait(body, walk.x, section=walk.section, mode=frozenset(walk.mode), fix={"energy": 820.0},
                           symmetry=walk.symmetry)  # fmt: skip
    run = stored_gait(body.with_parameters({"left.attack": 0.38397, "right.attack": 0.38397}))
    k0, bounds = (
        (16500.0, (11000.0, 16500.0)) if short else (body.values["left_leg.stiffness"], (9000.0, 30000.0))
    )
    stiff = body.with_parameters({"left_leg.stiffness": k0, "right_leg.stiffness": k0})
    start = find_body_gait(stiff, level.x, section=level.section, mode=frozenset(level.mode), fix={"energy": 820.0},
                           symmetry=level.symmetry, monodromy=False)  # fmt: skip
    k = branch(
        stiff,
        start,
        "left_leg.stiffness,right_leg.stiffness",
        -1.0,
        bounds,
        200.0,
        1000.0,
        30 if short else 60,
    )
    runner = body.with_parameters({"left.attack": 0.38397, "right.attack": 0.38397})
    r = branch(runner, run, "left_leg.stiffness,right_leg.stiffness", -1.0, (15000.0, 22000.0) if short else
               (10000.0, 40000.0), 200.0, 1000.0, 20 if short else 60)  # fmt: skip
    return {"walk": gait_row(walk), "walk_820": gait_row(level), "run": gait_row(run), "stiffness": k,
            "run_stiffness": r}  # fmt: skip


def simplest(short: bool) -> dict:
    """The simplest walker's long- and short-period gaits, how the long one moves with the foot
    mass, and its period doubling up the slope."""
    body = load_body(EXAMPLES / "simplest_walker.urdf")
    long = stored_gait(body)
    short_start = [0.97875, -0.19388, 0.19388, 0.19952, 0.03990, -0.18893, -0.20383]
    fast = find_body_gait(
        body, short_start, section=long.section, mode=frozenset(long.mode), symmetry=long.symmetry
    )
    ratios = []
    for m in (1e-2, 1e-3, 1e-4, 1e-5):
        other = body.with_parameters({"left_leg.mass": m, "right_leg.mass": m})
        g = find_body_gait(other, long.x, section=long.section, mode=frozenset(long.mode), symmetry=long.symmetry,
                           monodromy=False)  # fmt: skip
        names = dict(zip(g.names, g.x))
        ratios.append({"ratio": m, "success": g.success, "stance_angle": names["right_hip"],
                       "stance_rate": names["right_hipdot"]})  # fmt: skip
    start_slope, bounds = (0.0145, (0.014, 0.0156)) if short else (body.slope, (0.0, 0.02))
    steep = body.with_parameters({"ground.slope": start_slope})
    pd = branch(steep, stored_gait(steep), "ground.slope", 1.0, bounds, 0.0005, 0.002, 12 if short else 60)
    return {
        "long": gait_row(long),
        "short": gait_row(fast),
        "ratios": ratios,
        "slope": body.slope,
        "branch": pd,
    }


def quadruped() -> dict:
    """The bounding quadruped's pronk from its stored start, and a bound with the back leg at
    0.5 rad and the front leg's angle found (at 2 m/s, the pitch rate at the apex held)."""
    body = load_body(EXAMPLES / "bounding_quadruped.urdf")
    bounder = body.with_parameters({"back.attack": 0.5, "front.attack": 0.48})
    bound = find_body_gait(bounder, [0.365, 0.0, 2.0, 0.16937], section="apex", speed=2.0, fix={"thetadot": 0.16937},
                           free="front.attack")  # fmt: skip
    return {"pronk": gait_row(stored_gait(body)), "bound": gait_row(bound)}


def timing(rounds: int = 20) -> dict:
    """One return map of a biped (the SLIP run's half stride) and of a one-legged hopper (CHLS), on
    the Python path and the compiled core (and the hopper's on the generated tier, which bodies do
    not have), and the biped's exact monodromy: each call's best mean
    over ``rounds`` rounds through all of them (``bench.best_in_rounds``: the rows sample the same
    stretch of time), in s."""
    body = load_body(EXAMPLES / "slip_biped.urdf", {"left.attack": 0.38397, "right.attack": 0.38397})
    hopper = hp.load("chls")
    x = hp.find_gait(hopper, 5.0, analysis="fixed_point").x
    s = np.array([1.0, 4.4656])
    engines = ("python",) if hp.engine.unavailable() else ("python", "compiled")
    rows = []
    for engine in engines:
        P = StrideMap(BodySection(body, Section.parse("apex", body), frozenset()),
                      symmetry=Symmetry.parse("left=right", body), backend=engine)  # fmt: skip
        dyn = hp.engine.backend(engine)(hopper)
        rows.append({
            "slip_biped_half_stride": lambda P=P: P(s),
            "chls": lambda dyn=dyn: hp.return_map(dyn, x),
            "slip_biped_exact_monodromy": lambda P=P: P.jacobian(s),
        })  # fmt: skip
    if not hp.engine.generated_unavailable():
        engines += ("generated",)
        dyn = hp.engine.backend("generated")(hopper)
        rows.append({"chls": lambda dyn=dyn: hp.return_map(dyn, x)})
    return dict(zip(engines, best_in_rounds(rows, rounds)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--short", action="store_true", help="the continuations over narrow brackets only")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "data")
    args = p.parse_args(argv)
    data = {
        "provenance": provenance("bodies_study.py", argv),
        "compass_gait": compass(args.short),
        "simplest_walker": simplest(args.short),
        "slip_biped": slip(args.short),
        "bounding_quadruped": quadruped(),
        "timing": timing(),
        "short": args.short,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "bodies.json", data)
    print(f"wrote {args.out / 'bodies.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

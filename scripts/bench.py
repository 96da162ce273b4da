#!/usr/bin/env python3
"""Benchmark: return map, monodromy matrix and a whole Newton search on the compiled core, the
Python path on Pinocchio and the hand-derived one; the exact (variational) monodromy against
finite differences; and the cost of one parameter change applied to the model in place.

For CHLS and UTCS at the paper's tolerances (rtol 1e-8, atol 1e-10; the finite-difference
monodromy at the search's finite-difference tolerances 1e-10/1e-12, the variational one at
1e-12/1e-14), each timed as its best over ``--repeat`` rounds through all the rows (so that the
rows sample the same stretch of time on a machine whose speed drifts).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from provenance import machine, provenance, write_json

import hopper_pin as hp
from hopper_pin.dynamics import ClosedFormDynamics, PinocchioDynamics
from hopper_pin.engine import CompiledDynamics, GeneratedDynamics, generated_unavailable, unavailable
from hopper_pin.engine import backend as backend_class
from hopper_pin.gaits import GaitProblem, newton
from hopper_pin.hybrid import MAX_PHASE_EVALUATIONS, MAX_PHASE_TIME, collapsed_leg_length
from hopper_pin.maps import monodromy, return_map
from hopper_pin.settings import DEFAULT_ATOL, DEFAULT_RTOL, FD_ATOL, FD_RTOL, VARIATIONAL_RTOL


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_row(hopper, backend, method: str = "fd") -> tuple[dict, int]:
    """The timed calls of one row: one return map (through the API, and the core's call alone
    where there is a core), one monodromy matrix and one search (Newton with that method's
    Jacobian); and the search's Newton iterations."""
    dyn = backend(hopper)
    problem = GaitProblem(hopper, (("xdot", 5.0),), backend=backend, monodromy=method)
    u0 = problem.unknowns(hopper.guess)
    result = newton(problem, u0)
    x = problem.apex(result.u)
    calls = {"map": lambda: return_map(dyn, x)}
    core = getattr(dyn, "core", None)
    if core is not None:
        leg_min = collapsed_leg_length(hopper)
        calls["core"] = lambda: core.simulate(
            x, 1, DEFAULT_RTOL, DEFAULT_ATOL, MAX_PHASE_TIME, MAX_PHASE_EVALUATIONS, leg_min, 0.0
        )
    calls["dp"] = lambda: monodromy(dyn, x, 1e-6, FD_RTOL, FD_ATOL, method=method)
    calls["search"] = lambda: newton(
        GaitProblem(hopper, (("xdot", 5.0),), backend=backend, monodromy=method), u0
    )
    return calls, result.nit


CLOSED_LOOP = {"hops": 20, "noise": 0.01, "seed": 0, "contact": "bilateral", "preview": True}
"""The closed-loop runs timed by ``--stabilize``: hops over ground noise (m) of one seed."""
BATCH_SECONDS = 0.005
"""A fast call is repeated for this long in each round (one call right after the others' runs
ran with cold caches, up to 3x slower)."""


def best_in_rounds(rows: list[dict], rounds: int) -> list[dict]:
    """Each call's best mean time in a round over ``rounds`` rounds through all rows, so that
    every row's samples spread over the whole run (this machine's speed drifted by up to 2x over
    seconds)."""
    best = [dict.fromkeys(calls, float("inf")) for calls in rows]
    for _ in range(rounds):
        for calls, out in zip(rows, best):
            for name, call in calls.items():
                count, t0 = 0, time.perf_counter()
                while count == 0 or time.perf_counter() - t0 < BATCH_SECONDS:
                    call()
                    count += 1
                out[name] = min(out[name], (time.perf_counter() - t0) / count)
    return best


BODY_ROWS = (
    ("slip_biped", {"left.attack": 0.38397, "right.attack": 0.38397}, "apex", (1.0, 4.4656)),
    ("slip_biped", {}, None, None),
    ("compass_gait", {}, None, None),
    ("bounding_quadruped", {}, None, None),
)
"""The bodies timed by ``--bodies``: the SLIP biped's run (the half stride from a 1 m apex at
4.4656 m/s), and each example's stored start (its walk, the compass gait's, the pronk)."""


def bench_bodies(repeat: int) -> list[dict]:
    """One stride map (at the bodies' default tolerances and at the hoppers', rtol 1e-8 and atol
    1e-10), the exact and the central-difference monodromy of bodies with several feet on the
    Python path and the compiled core, beside a one-legged hopper's map (CHLS, its stored guess,
    at the hoppers' tolerances) on the same engines in the same rounds."""
    from hopper_pin.gaits import search_start
    from hopper_pin.hybrid import Section, Symmetry
    from hopper_pin.maps import BodySection, StrideMap, central_jacobian
    from hopper_pin.model import load_body

    engines = ("python",) if unavailable() else ("python", "compiled")
    labels, rows = [], []
    chls = hp.load("chls")
    x = hp.find_gait(chls, 5.0, analysis="fixed_point").x
    for engine in engines:
        dyn = backend_class(engine)(chls)
        labels.append(("chls", "apex", engine, len(x)))
        rows.append({"map": lambda dyn=dyn: return_map(dyn, x)})
    for name, overrides, section, state in BODY_ROWS:
        body = load_body(
            Path(__file__).resolve().parent.parent / "robots" / "examples" / f"{name}.urdf", overrides
        )
        start = search_start(body)
        section = section or start.section
        mode = frozenset() if section == "apex" else start.mode
        s = start.guess if state is None else list(state)
        for engine in engines:
            layout = BodySection(body, Section.parse(section, body), mode)
            symmetry = Symmetry.parse(start.symmetry, body) if start.symmetry else None
            P = StrideMap(layout, symmetry=symmetry, backend=engine)
            Q = StrideMap(layout, symmetry=symmetry, backend=engine, rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL)
            s = list(s)
            labels.append((name, section, engine, len(s)))
            rows.append({
                "map": lambda P=P, s=s: P(s),
                "map_hopper_tol": lambda Q=Q, s=s: Q(s),
                "exact": lambda P=P, s=s: P.jacobian(s),
                "fd": lambda P=P, s=s: central_jacobian(P, s, [1e-6 * max(1.0, abs(v)) for v in s]),
            })  # fmt: skip
    found = []
    keys = ("map", "map_hopper_tol", "exact", "fd")
    print(
        f"{'robot':<20} {'section':<18} {'engine':<9} {'map':>10} {'at 1e-8':>10} {'exact DP':>10} {'fd DP':>10}"
    )
    for (name, section, engine, size), t in zip(labels, best_in_rounds(rows, repeat)):
        cells = [f"{t[k] * 1e3:>7.3f} ms" if k in t else " " * 10 for k in keys]
        print(f"{name:<20} {section:<18} {engine:<9} " + " ".join(cells))
        found.append({"robot": name, "section": section, "engine": engine, "section_size": size}
                     | {f"{k}_ms": t[k] * 1e3 if k in t else None for k in keys})  # fmt: skip
    return found


def _no_work(task) -> list[dict]:
    return []


def bench_atlas() -> dict:
    """Grid points per second of a 4 x 8 CHLS atlas (speed x hip stiffness, the default
    settings) serial and on a 2-worker process pool, and the peak memory of the driving process
    (the queue, the store) for a 1e5-point dry run whose tasks do nothing."""
    import resource
    import tempfile
    from concurrent.futures import ProcessPoolExecutor

    from hopper_pin.atlas import AtlasGrid, AtlasSettings, AtlasTask, Axis, run
    from hopper_pin.io import AtlasStore

    spec = hp.load("chls").spec
    grid = AtlasGrid((Axis.parse("speed=4.6:5.4:4"), Axis.parse("hip.stiffness=8:12:8")))
    tasks = [AtlasTask(spec, grid, AtlasSettings(), t) for t in range(grid.tasks)]
    rates, found = {}, {"points": grid.size, "slices": grid.tasks}
    for label, workers in (("serial", 1), ("2-worker pool", 2)):
        with tempfile.TemporaryDirectory() as tmp, AtlasStore(tmp, label) as store:
            t0 = time.perf_counter()
            if workers == 1:
                run(tasks, lambda t, rows: store.put(t.index, rows))
            else:
                with ProcessPoolExecutor(workers) as pool:
                    run(tasks, lambda t, rows: store.put(t.index, rows), pool, in_flight=2 * workers)
            elapsed = time.perf_counter() - t0
        rates[label] = grid.size / elapsed
        found[label] = {"seconds": elapsed, "points_per_second": rates[label]}
        print(
            f"atlas {grid.size} points ({grid.tasks} slices), {label}: {elapsed:.1f} s, {rates[label]:.2f} points/s"
        )
    found["speedup"] = rates["2-worker pool"] / rates["serial"]
    print(f"speed-up on the pool: {found['speedup']:.2f}x")
    big = AtlasGrid((Axis.parse("speed=2:10:10"), Axis.parse("hip.stiffness=1:100:10000:log")))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with tempfile.TemporaryDirectory() as tmp, AtlasStore(tmp, "dry") as store:
        dry = (AtlasTask(spec, big, AtlasSettings(), t) for t in range(big.tasks))
        t0 = time.perf_counter()
        with ProcessPoolExecutor(2) as pool:
            run(list(dry), lambda t, rows: store.put(t.index, rows), pool, in_flight=4, work=_no_work)
        elapsed = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    found["dry_run"] = {"points": big.size, "tasks": big.tasks}
    found["dry_run"]["pool"] = {
        "seconds": elapsed,
        "peak_mb": after / 1024,
        "more_mb": (after - before) / 1024,
    }
    print(
        f"dry run, {big.size} points in {big.tasks} tasks, process pool: {elapsed:.1f} s; driver peak RSS "
        f"{after / 1024:.0f} MB ({(after - before) / 1024:.0f} MB more than before it)"
    )
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return found
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:  # fmt: skip
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with tempfile.TemporaryDirectory() as tmp, AtlasStore(tmp, "dry") as store:
            dry = [AtlasTask(spec, big, AtlasSettings(), t) for t in range(big.tasks)]
            t0 = time.perf_counter()
            run(
                dry,
                lambda t, rows: store.put(t.index, rows),
                client.get_executor(),
                in_flight=4,
                work=_no_work,
            )
            elapsed = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    found["dry_run"]["dask"] = {
        "seconds": elapsed,
        "peak_mb": after / 1024,
        "more_mb": (after - before) / 1024,
    }
    print(
        f"dry run, {big.size} points in {big.tasks} tasks, Dask LocalCluster (its scheduler in this process): "
        f"{elapsed:.1f} s; peak RSS {after / 1024:.0f} MB ({(after - before) / 1024:.0f} MB more than before it)"
    )
    return found


def bench_stabilize(repeat: int) -> list[dict]:
    """Milliseconds per simulated hop of closed-loop runs over 1 cm of ground noise (seed 0, 20
    hops): CHLS under LQR, UTCS under LQR with updates within the step and under the predictive law,
    each run on each backend (the gait and its linearization on the default one), with the
    paper's bilateral stance and preview (under the defaults UTCS falls at its first hop)."""
    from hopper_pin.control import (
        LoopConditions,
        design,
        ground_profile,
        linearized,
        run_closed_loop,
    )

    paper = LoopConditions(
        CLOSED_LOOP["contact"], CLOSED_LOOP["preview"]
    )  # under the defaults UTCS falls at once

    backends = [b for b in ("generated", "compiled", "python") if b == "python" or not unavailable()]
    if generated_unavailable() and "generated" in backends:
        backends.remove("generated")
    print(f"{'closed loop':<16} " + " ".join(f"{b:>14}" for b in backends))
    ground = ground_profile(CLOSED_LOOP["hops"], CLOSED_LOOP["noise"], seed=CLOSED_LOOP["seed"])
    found = []
    for name, kind in (("chls", "lqr"), ("utcs", "lqr-within"), ("utcs", "mpc")):
        hopper = hp.load(name)
        lin = linearized(hopper, hp.find_gait(hopper, 5.0, analysis="fixed_point").x)
        law, cells = design(lin, kind).law, []
        for backend in backends:
            times = []
            for _ in range(max(1, repeat // 5)):
                t0 = time.perf_counter()
                run = run_closed_loop(hopper, lin, law, ground, backend=backend, conditions=paper)
                times.append(time.perf_counter() - t0)
            hops = run.survived + (run.fall is not None)
            cells.append(f"{min(times) / hops * 1e3:>8.2f} ms/hop")
            found.append(
                {"model": name, "controller": kind, "backend": backend, "ms_per_hop": min(times) / hops * 1e3}
            )
        print(f"{name + ' ' + kind:<16} " + " ".join(cells))
    return found


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument(
        "--branch",
        type=int,
        default=0,
        metavar="N",
        help="also time an N-point UTCS speed branch (continuation)",
    )
    p.add_argument(
        "--atlas",
        action="store_true",
        help="also time a small CHLS atlas serial and on a 2-worker pool, and the driver's memory "
        "for a 1e5-point dry run",
    )
    p.add_argument(
        "--backend", choices=("python", "compiled", "generated"), default="compiled", help="for --branch"
    )
    p.add_argument(
        "--stabilize",
        action="store_true",
        help="time closed-loop runs (LQR, LQR within the step, MPC) on each backend instead",
    )
    p.add_argument(
        "--bodies",
        action="store_true",
        help="time bodies with several feet (stride maps, exact and central-difference monodromy) beside CHLS instead",
    )
    p.add_argument("--json", metavar="FILE", help="also write the numbers, with where and when, to FILE")
    args = p.parse_args(argv)
    print(f"machine: {machine()}")
    found = {}
    if args.atlas:
        found["atlas"] = bench_atlas()
    elif args.stabilize:
        found["stabilize"] = bench_stabilize(args.repeat)
    elif args.bodies:
        found["bodies"] = bench_bodies(args.repeat)
    else:
        found.update(bench_maps(args))
    if args.json:
        settings = {"repeat": args.repeat, "branch": args.branch, "backend": args.backend, "rtol": DEFAULT_RTOL,
                    "fd_rtol": FD_RTOL, "variational_rtol": VARIATIONAL_RTOL, "closed_loop": CLOSED_LOOP}  # fmt: skip
        write_json(
            Path(args.json), {"provenance": provenance("bench.py", argv), "settings": settings} | found
        )
    return 0


def bench_maps(args) -> dict:
    """The maps' table, the branch (``--branch``) and the parameter changes, printed and returned."""
    print(
        f"{'model':<6} {'backend':<12} {'DP by':<12} {'return map':>12} {'(core)':>10} {'monodromy':>12} "
        f"{'in maps':>8} {'search':>10} {'iters':>6}"
    )
    runs = (
        ("generated", GeneratedDynamics, "fd"),
        ("generated", GeneratedDynamics, "variational"),
        ("compiled", CompiledDynamics, "fd"),
        ("compiled", CompiledDynamics, "variational"),
        ("python", PinocchioDynamics, "fd"),
        ("python", PinocchioDynamics, "variational"),
        ("closed-form", ClosedFormDynamics, "fd"),
    )
    if unavailable():
        print(f"(no compiled rows: {unavailable()})")
        runs = runs[4:]
    elif generated_unavailable():
        print(f"(no generated rows: {generated_unavailable()})")
        runs = runs[2:]
    labels, rows, found = [], [], {"maps": [], "parameter_changes": []}
    for name in ("chls", "utcs"):
        hopper = hp.load(name)
        for label, backend, method in runs:
            calls, nit = bench_row(hopper, backend, method)
            labels.append((name, label, method, nit))
            rows.append(calls)
    for (name, label, method, nit), t in zip(labels, best_in_rounds(rows, args.repeat)):
        core = f"{t['core'] * 1e3:.3f} ms" if "core" in t else ""
        print(
            f"{name:<6} {label:<12} {method:<12} {t['map'] * 1e3:>9.3f} ms {core:>10} {t['dp'] * 1e3:>9.2f} ms "
            f"{t['dp'] / t['map']:>8.1f} {t['search']:>8.3f} s {nit:>6}"
        )
        found["maps"].append({
            "model": name, "backend": label, "method": method, "map_ms": t["map"] * 1e3,
            "core_ms": t["core"] * 1e3 if "core" in t else None, "monodromy_ms": t["dp"] * 1e3,
            "monodromy_in_maps": t["dp"] / t["map"], "search_s": t["search"], "iterations": nit,
        })  # fmt: skip
    if args.branch:
        from hopper_pin.continuation import GaitBranch, both_ways

        hopper = hp.load("utcs")
        problem = GaitBranch(hopper, "speed", backend=backend_class(args.backend))
        u0 = problem.start(hp.find_gait(hopper, 5.0, analysis="fixed_point").x)
        t0 = time.perf_counter()
        branch = both_ways(problem, u0, ds=0.02, ds_max=0.02, max_points=args.branch // 2 + 1, locate=True)
        elapsed = time.perf_counter() - t0
        n = len(branch.points)
        found["branch"] = {
            "backend": args.backend,
            "points": n,
            "seconds": elapsed,
            "message": branch.message,
        }
        print(
            f"UTCS speed branch ({args.backend}): {n} points in {elapsed:.1f} s ({elapsed / n:.3f} s per point), "
            f"{branch.message}"
        )
    print(f"{'change':<34} {'with_parameters':>16} {'load (parse the file)':>22}")
    hopper = hp.load("chls")
    t_load = best_of(lambda: hp.load("chls"), args.repeat)
    for change in ({"hip.stiffness": 12.0}, {"trunk.mass": 11.0}, {"d": 0.1}, {"foot.radius": 0.05}):
        t = best_of(lambda c=change: hopper.with_parameters(c), args.repeat * 10)
        print(f"{str(change):<34} {t * 1e3:>13.2f} ms {t_load * 1e3:>19.2f} ms")
        found["parameter_changes"].append(
            {"change": change, "with_parameters_ms": t * 1e3, "load_ms": t_load * 1e3}
        )
    return found


if __name__ == "__main__":
    sys.exit(main())

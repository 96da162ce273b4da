"""``hopper stabilize``: keep an unstable gait hopping over uneven ground with step-to-step
feedback (``stabilize.py``), and report what it took."""

from __future__ import annotations

import argparse

import numpy as np

from hopper_pin.control.stabilize import default_bounds
from hopper_pin.settings import DEFAULT_INPUTS, LQR_R

MAX_HOPS = 100_000


def add_parser(sub, common) -> None:
    p = sub.add_parser(
        "stabilize",
        parents=[common(progress=False)],
        help="keep a gait hopping over uneven ground with step-to-step feedback (LQR, MPC or deadbeat)",
        description="Find the gait whose whole state comes back with energy inputs within the step, "
        "linearize the step map there, design a law and run the closed loop over uneven ground.",
    )
    p.add_argument("--speed", type=float, default=5.0, help="forward speed at apex, m/s (default 5)")
    p.add_argument(
        "--controller",
        choices=("lqr", "lqr-within", "mpc", "deadbeat", "passive"),
        default="lqr-within",
        help="lqr: discrete LQR on the step map, every input chosen at apex; lqr-within (default): "
        "the same gain, the inputs within the step solved for again at touchdown and at the bottom "
        "from the state there; mpc: LQR's cost with each step predicted by the model (one step ahead)",
    )
    p.add_argument(
        "--inputs",
        default=",".join(DEFAULT_INPUTS),
        help=f"inputs, NAME (set at apex), NAME@touchdown or NAME@bottom (the bottom of the stance), "
        f"comma-separated (default {','.join(DEFAULT_INPUTS)})",
    )
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="INPUT=LOW:HIGH",
        help="bounds of an input (default: rest angles within 0.3 rad of the model's, the leg's rest "
        "length within 10%%)",
    )
    p.add_argument("--q", type=float, default=1.0, help="LQR state weight (times the identity; default 1)")
    p.add_argument("--r", type=float, default=None, help="input weight (times the identity; default 10)")
    p.add_argument("--hops", type=int, default=1000, help="hops to run (default 1000)")
    p.add_argument(
        "--ground-noise", type=float, default=0.0, help="std of the ground height per touchdown, m"
    )
    p.add_argument(
        "--step-down", type=float, default=0.0, help="a drop of the ground at the 10th touchdown, m"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the ground noise (default 0)")
    p.add_argument(
        "--robustness", action="store_true", help="also the largest step down and up recovered and the basin"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="with --robustness: local processes for the basin's runs (default and at most: the machine's cores)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="with --robustness: run the basin on a Dask scheduler tcp://HOST:PORT, or 'local' (as hopper atlas)",
    )
    p.set_defaults(run=_stabilize, default_model="chls")


def _bounds(hopper, items, names) -> dict[str, tuple[float, float]]:
    """Each input's bounds: ``--bound`` where given, else ``stabilize.default_bounds``."""
    from hopper_pin.cli.main import UsageError

    out = default_bounds(hopper, names)
    for item in items:
        name, sep, rng = item.partition("=")
        low, sep2, high = rng.partition(":")
        try:
            lo, hi = float(low), float(high)
        except ValueError:
            lo = hi = float("nan")
        if not sep or not sep2 or name not in names or not lo < hi:
            raise UsageError(
                f"--bound {item!r}: expected INPUT=LOW:HIGH, LOW < HIGH, INPUT one of {', '.join(names)}"
            )
        out[name] = (lo, hi)
    return out


def _stabilize(args: argparse.Namespace) -> int:
    from hopper_pin.cli.main import NoResult, UsageError, _check_common, _check_speed, _load
    from hopper_pin.control.stabilize import (
        StepInputs,
        basin,
        controlled_cycle,
        design,
        gait_sensitivity_norm,
        ground_profile,
        largest_step,
        linearize_step,
        passive_loop,
        run_closed_loop,
    )
    from hopper_pin.gaits.find import find_gait
    from hopper_pin.io.results import strict_json, write

    _check_common(args)
    _check_speed(args.speed)
    if not 1 <= args.hops <= MAX_HOPS:
        raise UsageError(f"--hops: expected 1..{MAX_HOPS}, got {args.hops}")
    for name in ("ground_noise", "step_down"):
        v = getattr(args, name)
        if not (np.isfinite(v) and 0 <= abs(v) <= 1.0) or (name == "ground_noise" and v < 0):
            raise UsageError(f"--{name.replace('_', '-')}: expected 0..1 m, got {v}")
    if (args.workers is not None or args.scheduler) and not args.robustness:
        raise UsageError("--workers, --scheduler: they run the basin of --robustness; add --robustness")
    if args.robustness:
        from hopper_pin.cli.atlas import _local_workers, check_scheduler

        workers = _local_workers(args.workers)
        if args.scheduler:
            check_scheduler(args.scheduler)
    r = LQR_R if args.r is None else args.r
    if not (args.q > 0 and r > 0 and np.isfinite(args.q) and np.isfinite(r)):
        raise UsageError(f"--q, --r: expected positive weights, got {args.q}, {r}")
    hopper = _load(args, args.default_model)
    names = tuple(n.strip() for n in args.inputs.split(",") if n.strip())
    StepInputs.parse(hopper, names)  # the names, before their bounds read the model's values
    inputs = StepInputs.parse(hopper, names, _bounds(hopper, args.bound, names))
    if args.dry_run:
        return 0
    gait = find_gait(hopper, args.speed, analysis="fixed_point")
    if not gait.fixed_points:
        raise NoResult(f"no fixed point at {args.speed:g} m/s to stabilize ({gait.message})")
    n, m = hopper.layout.section_size, len(inputs.names)
    if args.controller == "passive":
        lin, K = passive_loop(hopper, gait.x, inputs)
        law = K
        print(f"{hopper.name}: the passive gait at {args.speed:g} m/s, no feedback")
    else:
        cycle = controlled_cycle(hopper, gait.x, inputs)
        lin = linearize_step(hopper, cycle, inputs)
        d = design(lin, args.controller, args.q * np.eye(n), r * np.eye(m))
        K, law = d.K, d.law
        open_loop = np.abs(np.linalg.eigvals(lin.A))
        print(
            f"{hopper.name}: the cycle at {args.speed:g} m/s whose whole state comes back (residual {cycle.residual:.1e})"
        )
        print("  inputs at the cycle: " + ", ".join(f"{a} = {b:.6g}" for a, b in zip(inputs.names, cycle.u)))
        print(
            f"  open-loop multipliers |mu|: {', '.join(f'{m:.4g}' for m in sorted(open_loop, reverse=True))}"
        )
        print(f"  {d.controllability.message}")
        print(f"  {args.controller}: closed-loop spectral radius {d.spectral_radius:.4g} "
              f"(|mu|: {', '.join(f'{abs(m):.3g}' for m in d.multipliers)}); "
              f"gait sensitivity norm {gait_sensitivity_norm(lin, K, hopper):.4g}")  # fmt: skip
    ground = ground_profile(args.hops, args.ground_noise, args.step_down, seed=args.seed)
    run = run_closed_loop(hopper, lin, law, ground)
    print(
        f"  {run.survived} of {run.hops} hops (ground noise {args.ground_noise:g} m, step down {args.step_down:g} m, "
        f"seed {args.seed})" + (f"; fell: {run.fall}" if run.fall else "")
    )
    print(
        f"  RMS deviation from the cycle {run.rms_deviation:.3g}; RMS input change per hop {run.rms_input:.3g}; "
        f"energy injected per hop {run.injected_per_hop:.4g} J (the cycle's energy {run.cycle_energy:.4g} J)"
    )
    extra = {}
    if args.robustness and args.controller != "passive":
        from hopper_pin.cli.atlas import _executor

        extra = {
            "largest_step_down": largest_step(hopper, lin, law),
            "largest_step_up": largest_step(hopper, lin, law, up=True),
        }
        with _executor(args, workers) as (executor, _):
            extra["basin_fraction"] = basin(hopper, lin, law, executor=executor)
        print("  largest step down {largest_step_down:.3g} m, up {largest_step_up:.3g} m recovered; "
              "basin fraction {basin_fraction:.2f} (z +-2 cm x xdot +-0.2 m/s, 5 x 5)".format(**extra))  # fmt: skip
    if args.json:
        updates = [
            {"at": u.timing, "inputs": [inputs.names[i] for i in u.rest], "state": u.y.tolist(),
             "K_state": u.K_y.tolist(), "K_set": u.K_set.tolist()}
            for u in getattr(law, "updates", ())
        ]  # fmt: skip
        payload = {
            "kind": "stabilize", "model": hopper.name, "robot": hopper.spec.to_json(), "controller": args.controller,
            "inputs": list(inputs.names), "cycle": {"apex": lin.cycle.x.tolist(), "u": lin.cycle.u.tolist()},
            "K": K.tolist(), "q": args.q, "r": r, "updates": updates,
            "survived": run.survived, "hops": run.hops, "fall": run.fall,
            "rms_deviation": run.rms_deviation, "rms_input": run.rms_input, "injected_per_hop": run.injected_per_hop,
            "cycle_energy": run.cycle_energy, "ground": run.ground.tolist(), "apexes": run.apexes.tolist(), **extra,
        }  # fmt: skip
        write(args.json, strict_json(payload))
    return 0 if run.fall is None else 1


def add_view_options(p) -> None:
    """``hopper view --stabilized`` and its options."""
    p.add_argument(
        "--stabilized",
        action="store_true",
        help="show a run under step-to-step feedback (the default inputs) over uneven ground",
    )
    p.add_argument(
        "--controller",
        choices=("lqr", "lqr-within", "mpc"),
        default="lqr-within",
        help="with --stabilized: the law (default lqr-within, LQR updating the inputs within the "
        "step; lqr chooses them all at apex; mpc predicts each step with the model)",
    )
    p.add_argument("--hops", type=int, default=20, help="with --stabilized: hops to show (default 20)")
    p.add_argument(
        "--step-down",
        type=float,
        default=0.05,
        help="with --stabilized: ground drop at the 10th touchdown, m (default 0.05)",
    )
    p.add_argument(
        "--ground-noise", type=float, default=0.0, help="with --stabilized: std of the ground height, m"
    )
    p.add_argument("--seed", type=int, default=0, help="with --stabilized: seed of the ground noise")


def stabilized_frames(hopper, apex: np.ndarray, args: argparse.Namespace):
    """The frames, CoM trace, ground pieces and a one-line description of a stabilized run from
    the gait at ``apex`` (``hopper view --stabilized``)."""
    from hopper_pin.cli.main import NoResult, UsageError
    from hopper_pin.control.stabilize import (
        design,
        ground_profile,
        linearized,
        run_closed_loop,
    )
    from hopper_pin.viz.scene import frames_from, stitch

    if not 1 <= args.hops <= 1000 or not 0 <= args.ground_noise <= 1 or not abs(args.step_down) <= 1:
        raise UsageError(
            f"--hops 1..1000, --ground-noise 0..1 m, --step-down -1..1 m; got {args.hops}, {args.ground_noise:g}, {args.step_down:g}"
        )
    lin = linearized(hopper, apex)
    law = design(lin, args.controller).law
    ground = ground_profile(args.hops, args.ground_noise, args.step_down, seed=args.seed)
    run = run_closed_loop(hopper, lin, law, ground, record=True)
    if not run.recorded:
        raise NoResult(f"nothing to show: {run.fall}")
    parts = [
        (frames_from(sim, dyn, args.fps, args.playback), h) for sim, dyn, h in run.recorded if sim.trajectory
    ]
    frames = stitch(parts)
    trace = frames.y[:, :2]
    tds = list(run.touchdown_x)
    edges = (
        [tds[0] - 5.0] + [(a + b) / 2 for a, b in zip(tds, tds[1:])] + [tds[-1] + 5.0] if tds else [-5.0, 5.0]
    )
    pieces = [(edges[i], edges[i + 1], float(ground[i])) for i in range(len(edges) - 1)]
    hopped = len(run.touchdown_x)
    what = (
        f"{hopper.name}: {args.controller.upper()} over the ground ({args.step_down:g} m down at the 10th touchdown, noise "
        f"{args.ground_noise:g} m): {hopped} of {args.hops} hops"
        + (f", fell: {run.fall}" if run.fall else "")
    )
    return frames, trace, pieces, what

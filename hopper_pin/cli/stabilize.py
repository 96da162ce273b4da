"""``hopper stabilize``: an unstable gait kept hopping over uneven ground by step-to-step
feedback (``hopper_pin.control``), and what it took; on a body with several feet, its gait kept
going by inputs set at the section (``body_stabilize.py``)."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli import body_stabilize
from hopper_pin.cli.body_stabilize import BodyStabilizeSettings
from hopper_pin.cli.common import (
    MapOptions,
    NoResult,
    UsageError,
    add_scheduler,
    add_speed,
    add_workers,
    check_scheduler,
    check_shared,
    check_speed,
    check_weights,
    executor,
    hopper_options,
    load_hopper,
    parse_bounds,
    robot_description,
    shared_options,
    workers,
)
from hopper_pin.settings import DEFAULT_INPUTS, LQR_R

if TYPE_CHECKING:
    from hopper_pin.control import StepInputs
    from hopper_pin.model import Hopper

MAX_HOPS = 100_000
LAWS = {
    "lqr": "lqr: discrete LQR on the step map, every input chosen at apex",
    "lqr-within": "lqr-within (default): the same gain, the inputs within the step solved for again at "
    "touchdown and at the bottom from the state there",
    "mpc": "mpc: LQR's cost with each step predicted by the model (one step ahead)",
    "deadbeat": "deadbeat: every multiplier placed near zero",
    "passive": "passive: no feedback",
}
CONTROLLERS = tuple(LAWS)


@dataclass(frozen=True)
class ClosedLoopOptions:
    """The law and the ground of a closed-loop run: noise (m, std per touchdown), a drop at the
    10th touchdown (m) and the noise's seed; the contact, the preview and the sensor noise
    (``control.LoopConditions``'s)."""

    controller: str
    hops: int
    ground_noise: float
    step_down: float
    seed: int
    contact: str = "unilateral"
    preview: bool = False
    sensor_noise: float = 0.0

    def conditions(self):
        """The run's ``control.LoopConditions`` (the sensor noise drawn from its own stream of
        the seed)."""
        from hopper_pin.control import LoopConditions

        return LoopConditions(self.contact, self.preview, self.sensor_noise, self.seed + 1)


@dataclass(frozen=True)
class StabilizeSettings:
    """What ``hopper stabilize`` runs: the robot, the gait's speed, the inputs, the law's weights,
    the ground and (``robustness``) where the basin's runs go."""

    hopper: Hopper
    speed: float
    inputs: StepInputs
    q: float
    r: float
    closed_loop: ClosedLoopOptions
    robustness: bool
    workers: int
    scheduler: str | None
    maps: MapOptions
    json: str | None


def add_closed_loop_options(
    p: argparse.ArgumentParser, controllers: tuple[str, ...] = CONTROLLERS, more: str = ""
) -> None:
    """The law and the ground, for ``hopper stabilize`` and ``hopper view --stabilized`` (which
    shows ``controllers`` only); ``more`` ends the law's help."""
    p.add_argument(
        "--controller",
        choices=controllers,
        default="lqr-within",
        help="; ".join(LAWS[c] for c in controllers) + more,
    )
    p.add_argument("--hops", type=int, default=1000, help="hops to run (default 1000)")
    p.add_argument(
        "--ground-noise", type=float, default=0.0, help="std of the ground height per touchdown, m"
    )
    p.add_argument(
        "--step-down", type=float, default=0.0, help="a drop of the ground at the 10th touchdown, m"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the ground noise (default 0)")
    p.add_argument(
        "--preview",
        action="store_true",
        help="a hopper's controller sees its apex height above the coming touchdown's ground, which no "
        "robot measures (default: above the last touchdown's)",
    )


def closed_loop_options(args: argparse.Namespace, max_hops: int) -> ClosedLoopOptions:
    if not 1 <= args.hops <= max_hops:
        raise UsageError(f"--hops: expected 1..{max_hops}, got {args.hops}")
    for name in ("ground_noise", "step_down"):
        v = getattr(args, name)
        if not (math.isfinite(v) and 0 <= abs(v) <= 1.0) or (name == "ground_noise" and v < 0):
            raise UsageError(f"--{name.replace('_', '-')}: expected 0..1 m, got {v}")
    if args.seed < 0:
        raise UsageError(f"--seed: expected a whole number >= 0, got {args.seed}")
    noise = getattr(args, "measurement_noise", None) or 0.0
    if not (math.isfinite(noise) and 0 <= noise <= 1):
        raise UsageError(f"--measurement-noise: expected 0..1 (each coordinate's unit), got {noise}")
    return ClosedLoopOptions(
        args.controller, args.hops, args.ground_noise, args.step_down, args.seed,
        getattr(args, "contact", None) or "unilateral", args.preview, noise,
    )  # fmt: skip


HOPPER_DEFAULTS = {"inputs": ",".join(DEFAULT_INPUTS), "hops": 1000, "ground_noise": 0.0, "step_down": 0.0,
                   "controller": "lqr-within"}  # fmt: skip
"""The defaults of a hopper's options that a body's command line must not give (None in the parser)."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "stabilize",
        parents=[shared_options(tolerances=False)],
        help="keep an unstable gait alive with step-to-step feedback (a hopper over uneven ground: LQR, MPC or deadbeat; a body: LQR or deadbeat)",
        description="Find the gait whose whole state comes back with energy inputs within the step, "
        "linearize the step map there, design a law and run the closed loop over uneven ground. On a body "
        "with several feet (--urdf): find its gait, linearize its section map in inputs set at the section "
        "once per map period (--input), design a law and run the closed loop from a perturbation.",
    )
    add_speed(p, bodies=True)
    p.add_argument(
        "--inputs",
        default=None,
        help=f"a hopper's inputs, NAME (set at apex), NAME@touchdown or NAME@bottom (the bottom of the stance), "
        f"comma-separated (default {','.join(DEFAULT_INPUTS)}; a body's: --input)",
    )
    p.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="INPUT=LOW:HIGH",
        help="bounds of an input (default: rest angles and a body's angles of attack within 0.3 rad of the "
        "model's, the leg's rest length within 10%%)",
    )
    p.add_argument("--q", type=float, default=1.0, help="LQR state weight (times the identity; default 1)")
    p.add_argument(
        "--r", type=float, default=LQR_R, help=f"input weight (times the identity; default {LQR_R:g})"
    )
    add_closed_loop_options(
        p, more="; a body with several feet: lqr (its default), deadbeat (the controllable modes) or passive"
    )
    p.add_argument(
        "--robustness", action="store_true", help="also the largest step down and up recovered and the basin"
    )
    add_workers(p, "the basin's runs (with --robustness)")
    add_scheduler(p, "the basin's runs (with --robustness)")
    body_stabilize.add_options(p)
    p.set_defaults(module=__name__, **dict.fromkeys(HOPPER_DEFAULTS))


def _bounds(hopper: Hopper, items: list[str], names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """Each input's bounds: ``--bound`` where given, else ``control.default_bounds``."""
    from hopper_pin.control import default_bounds

    return default_bounds(hopper, names) | parse_bounds(items, names)


def settings(args: argparse.Namespace) -> StabilizeSettings | BodyStabilizeSettings:
    desc = robot_description(args, "chls")
    if desc.is_body:
        return body_stabilize.settings(args, desc)
    speed, _ = hopper_options(args, allow=("contact",))
    robot = args.urdf[0] if args.urdf else (args.model or "chls")
    body_stabilize.refuse(
        args, body_stabilize.BODY_ONLY, f"an option of bodies with several feet; {robot} is a hopper"
    )
    for name, default in HOPPER_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)
    maps = check_shared(args)
    check_speed(speed)
    closed_loop = closed_loop_options(args, MAX_HOPS)
    if (args.workers is not None or args.scheduler) and not args.robustness:
        raise UsageError("--workers, --scheduler: they run the basin of --robustness; add --robustness")
    count = workers(args.workers) if args.robustness else 1
    if args.scheduler:
        check_scheduler(args.scheduler)
    check_weights(args.q, args.r)
    from hopper_pin.control import StepInputs

    hopper = load_hopper(args, "chls")
    names = tuple(n.strip() for n in args.inputs.split(",") if n.strip())
    StepInputs.parse(hopper, names)  # the names, before their bounds read the model's values
    inputs = StepInputs.parse(hopper, names, _bounds(hopper, args.bound, names))
    return StabilizeSettings(
        hopper, speed, inputs, args.q, args.r, closed_loop, args.robustness, count, args.scheduler,
        maps, args.json,
    )  # fmt: skip


def run(s: StabilizeSettings | BodyStabilizeSettings) -> int:
    if isinstance(s, BodyStabilizeSettings):
        return body_stabilize.run(s)
    import numpy as np

    from hopper_pin.control import (
        basin,
        controlled_cycle,
        cycle_start_force,
        design,
        gait_sensitivity_norm,
        ground_profile,
        largest_step,
        linearize_step,
        passive_loop,
        run_closed_loop,
    )
    from hopper_pin.gaits import find_gait
    from hopper_pin.io import stabilize_to_json, write

    hopper, inputs, c, engine = s.hopper, s.inputs, s.closed_loop, s.maps.backend
    gait = find_gait(hopper, s.speed, analysis="fixed_point", backend=engine)
    if not gait.fixed_points:
        raise NoResult(f"no fixed point at {s.speed:g} m/s to stabilize ({gait.message})")
    n, m = hopper.layout.section_size, len(inputs.names)
    if c.controller == "passive":
        lin, K = passive_loop(hopper, gait.x, inputs)
        law = K
        print(f"{hopper.name}: the passive gait at {s.speed:g} m/s, no feedback")
    else:
        cycle = controlled_cycle(hopper, gait.x, inputs, backend=engine)
        lin = linearize_step(hopper, cycle, inputs, backend=engine)
        d = design(lin, c.controller, s.q * np.eye(n), s.r * np.eye(m))
        K, law = d.K, d.law
        open_loop = np.abs(np.linalg.eigvals(lin.A))
        print(
            f"{hopper.name}: the cycle at {s.speed:g} m/s whose whole state comes back (residual {cycle.residual:.1e})"
        )
        print("  inputs at the cycle: " + ", ".join(f"{a} = {b:.6g}" for a, b in zip(inputs.names, cycle.u)))
        print(
            f"  open-loop multipliers |mu|: {', '.join(f'{m:.4g}' for m in sorted(open_loop, reverse=True))}"
        )
        print(f"  {d.controllability.message}")
        print(f"  {c.controller}: closed-loop spectral radius {d.spectral_radius:.4g} "
              f"(|mu|: {', '.join(f'{abs(m):.3g}' for m in d.multipliers)}); "
              f"gait sensitivity norm {gait_sensitivity_norm(lin, K, hopper):.4g}")  # fmt: skip
    ground = ground_profile(c.hops, c.ground_noise, c.step_down, seed=c.seed)
    conditions = c.conditions()
    run = run_closed_loop(hopper, lin, law, ground, backend=engine, conditions=conditions)
    cycle_force = cycle_start_force(hopper, lin, law, backend=engine)
    for line in closed_loop_report(run, c, cycle_force):
        print(line)
    extra = {}
    if s.robustness and c.controller != "passive":
        extra = {
            "largest_step_down": largest_step(hopper, lin, law, backend=engine, conditions=conditions),
            "largest_step_up": largest_step(hopper, lin, law, up=True, backend=engine, conditions=conditions),
        }
        with executor(s.scheduler, s.workers) as (pool, _):
            extra["basin_fraction"] = basin(
                hopper, lin, law, executor=pool, backend=engine, conditions=conditions
            )
        print("  largest step down {largest_step_down:.3g} m, up {largest_step_up:.3g} m recovered; "
              "basin fraction {basin_fraction:.2f} (z +-2 cm x xdot +-0.2 m/s, 5 x 5)".format(**extra))  # fmt: skip
    if s.json:
        extra["cycle_start_grf_z"] = cycle_force
        write(s.json, stabilize_to_json(hopper, c.controller, inputs, lin, law, K, s.q, s.r, run, extra))
    return 0 if run.fall is None else 1


def closed_loop_report(run, c: ClosedLoopOptions, cycle_force: float | None) -> list[str]:
    """The lines of a hopper's closed-loop run (``control.ClosedLoopRun``): what it assumed, how
    far it got, the ground force where stances started (``cycle_force``: the controlled cycle's
    own, N), each input's account and the energy balance."""
    import numpy as np

    lines = [
        f"  {run.conditions.label}",
        f"  {run.survived} of {run.hops} hops (ground noise {c.ground_noise:g} m, step down {c.step_down:g} m, "
        f"seed {c.seed})" + (f"; fell: {run.fall}" if run.fall else ""),
    ]
    if cycle_force is not None and cycle_force < 0:
        lines.append(
            f"  the controlled cycle itself starts its stance with the ground pulling (f_z {cycle_force:.4g} N "
            "on level ground): no law about it keeps this gait on a ground that only pushes"
        )
    if run.survived:
        lines.append(
            f"  hops whose stance started with the ground pulling: {run.pulling_hops} of {run.survived} "
            f"(least vertical force at a stance's start {run.start_grf_z.min():.4g} N)"
        )
        lines.append(
            f"  RMS deviation from the cycle {run.rms_deviation:.3g} (section units, every coordinate)"
        )
        lines.append(
            "  inputs (each in its own unit; work in J over the hops survived, positive and negative apart):"
        )
        for a in run.accounts:
            lines.append(
                f"    {a.name:<22} RMS change {a.rms_change:.3g}; work +{a.positive_work:.4g} / {a.negative_work:.4g} J"
            )
        lines.append(
            f"  energy injected per hop: net {run.injected_per_hop:.4g} J, gross {run.gross_per_hop:.4g} J "
            f"(absorbed {run.absorbed_per_hop:.4g} J); the cycle's energy {run.cycle_energy:.4g} J; "
            f"cost of transport {run.cost_of_transport:.3g}"
        )
        lines.append(
            "  every input changes at an instant (a step in a rest): its work is impulsive, no power within a phase"
        )
        lines.append(
            f"  energy balance per hop (apex to apex, with every input's work and the impact's and liftoff's "
            f"changes) closes to {np.abs(run.energy_residual).max():.1e} J"
        )
    return lines

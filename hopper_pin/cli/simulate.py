"""``hopper simulate``: the hybrid dynamics from an apex state, each apex reached."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli.common import (
    MapOptions,
    UsageError,
    add_apex,
    check_shared,
    load_hopper,
    robot_description,
    shared_options,
)

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.model import Hopper


@dataclass(frozen=True)
class SimulateSettings:
    """What ``hopper simulate`` runs: the robot, the start and the number of steps."""

    hopper: Hopper
    apex: np.ndarray
    steps: int
    maps: MapOptions
    json: str | None
    contact: str = "bilateral"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        parents=[shared_options()],
        help="simulate a hopper from an apex state",
        description="Simulate the hybrid dynamics from an apex state and print each apex reached.",
    )
    add_apex(p)
    p.add_argument("--steps", type=int, default=5, help="number of apex-to-apex steps (default 5)")
    p.add_argument(
        "--contact",
        choices=("bilateral", "unilateral"),
        default="bilateral",
        help="bilateral (default: the paper's stance, any force) or unilateral (a stance that would start with "
        "the ground pulling is the fall ground_pulls)",
    )
    p.set_defaults(module=__name__)


def settings(args: argparse.Namespace) -> SimulateSettings:
    if args.steps < 1:
        raise UsageError(f"--steps: expected a whole number >= 1, got {args.steps}")
    maps = check_shared(args)
    desc = robot_description(args, "chls")
    if desc.is_body:
        raise UsageError(
            f"{desc.source}: a body with several feet: hopper simulate runs a one-footed hopper from its apex; a body's "
            "gait: hopper find-gait, view, plot, continue, atlas or stabilize"
        )
    hopper = load_hopper(args, "chls")
    if args.apex is not None:
        apex = hopper.layout.parse(args.apex)
    elif hopper.guess is not None:
        apex = hopper.guess
    else:
        raise UsageError(f"--apex: required, {hopper.source} stores no guess")
    return SimulateSettings(hopper, apex, args.steps, maps, args.json, args.contact)


def run(s: SimulateSettings) -> int:
    from hopper_pin.engine import backend
    from hopper_pin.hybrid import simulate
    from hopper_pin.io import simulation_to_json, write
    from hopper_pin.viz import simulation_table

    dyn = backend(s.maps.backend)(s.hopper)
    sim = simulate(dyn, s.apex, s.steps, rtol=s.maps.rtol, atol=s.maps.atol, contact=s.contact)
    print(simulation_table(sim, dyn, s.maps.rtol, s.maps.atol))
    print(f"{s.contact} contact")
    if s.json:
        settings = {"rtol": s.maps.rtol, "atol": s.maps.atol, "steps": s.steps, "contact": s.contact}
        write(s.json, simulation_to_json(sim, s.hopper, settings))
    return 0 if sim.success else 1

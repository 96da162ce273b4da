"""``hopper stabilize`` on a body with several feet: its gait (found as ``find-gait`` finds it,
``body_view.search_settings``) kept going by inputs set at the section once per map period
(``hopper_pin.control.body_control``), from a perturbation and under measurement noise.

Also the refusal of one kind of robot's options on the other's command line (:func:`refuse`)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hopper_pin.cli import body_view
from hopper_pin.cli.body_gait import BodyGaitSettings
from hopper_pin.cli.common import UsageError, check_shared, check_weights, parse_bounds

if TYPE_CHECKING:
    from hopper_pin.control import BodyDesign, BodyInputs, BodyLinearization, BodyRun
    from hopper_pin.gaits import BodyGait
    from hopper_pin.model import Body

DEFAULT_PERIODS = 200
MAX_PERIODS = 10_000
"""Map periods a body's closed-loop run takes by default, and at most."""
BODY_ONLY = ("input", "periods", "perturb", "guess", "fix")
"""A body's options of ``hopper stabilize`` that a hopper's command line refuses (beside the
section, stance, symmetry and contact, which ``common.hopper_options`` refuses)."""
HOPPER_ONLY = ("inputs", "hops", "ground_noise", "step_down", "robustness", "workers", "scheduler")
"""A hopper's options of ``hopper stabilize`` that a body's command line refuses."""
HOPPER_LAWS = ("lqr-within", "mpc")
"""The hopper's laws that a body has not: they act within the hopper's step."""


@dataclass(frozen=True)
class BodyStabilizeSettings:
    """What ``hopper stabilize`` runs on a body: the search for its gait (find-gait's settings),
    the inputs, the law and its weights, the run's periods, its start's perturbation (section
    coordinate -> offset, its unit), the measurement noise's standard deviation (section units)
    and seed, and the JSON file."""

    search: BodyGaitSettings
    inputs: BodyInputs
    controller: str
    q: float
    r: float
    periods: int
    perturbation: Mapping[str, float]
    noise: float
    seed: int
    json: str | None


def add_options(p: argparse.ArgumentParser) -> None:
    """A body's options of ``hopper stabilize``: the inputs and the run, and the search's
    (``body_view.add_body_options``)."""
    g = p.add_argument_group("bodies with several feet: inputs set at the section, the run")
    g.add_argument(
        "--input", action="append", default=[], metavar="PARAM[,PARAM...]",
        help="an input set at the section once per map period: a registry parameter, or several joined by "
        "commas that move together (one value); e.g. --input front.attack --input back.attack, or --input "
        "left.attack,right.attack",
    )  # fmt: skip
    g.add_argument(
        "--periods", type=int, default=None, help=f"map periods to run (default {DEFAULT_PERIODS})"
    )
    g.add_argument(
        "--perturb", action="append", default=[], metavar="NAME=VALUE",
        help="start off the gait by VALUE in a section coordinate (its unit: m, rad, m/s, rad/s), e.g. theta=0.01",
    )  # fmt: skip
    g.add_argument(
        "--measurement-noise", type=float, default=None, metavar="SIGMA",
        help="std of the normal noise on every measured section coordinate each period (a hopper's: at each "
        "apex), in its unit (default 0; drawn with --seed)",
    )  # fmt: skip
    body_view.add_body_options(p)


def refuse(args: argparse.Namespace, options: Iterable[str], why: str) -> None:
    """UsageError naming the first of ``options`` (attributes of ``args``) that was given."""
    for attr in options:
        value = getattr(args, attr, None)
        if value is not None and value is not False and value != []:
            raise UsageError(f"--{attr.replace('_', '-')}: {why}")


def settings(args: argparse.Namespace, desc) -> BodyStabilizeSettings:
    """The body's run from the options, the file's stored start filling what they leave out."""
    from hopper_pin.control import BODY_LAWS

    refuse(args, HOPPER_ONLY, f"an option of one-legged hoppers; {desc.source} is a body with several feet")
    controller = args.controller or "lqr"
    if controller in HOPPER_LAWS:
        raise UsageError(f"--controller {controller}: a hopper's law; a body's are {', '.join(BODY_LAWS)}")
    periods = DEFAULT_PERIODS if args.periods is None else args.periods
    if not 1 <= periods <= MAX_PERIODS:
        raise UsageError(f"--periods: expected 1..{MAX_PERIODS}, got {periods}")
    noise = 0.0 if args.measurement_noise is None else args.measurement_noise
    if not (math.isfinite(noise) and 0 <= noise <= 1):
        raise UsageError(f"--measurement-noise: expected 0..1 (each coordinate's unit), got {noise}")
    if args.seed < 0:
        raise UsageError(f"--seed: expected a whole number >= 0, got {args.seed}")
    check_weights(args.q, args.r)
    check_shared(args, body=True)
    search = body_view.search_settings(args, desc)
    if not args.input:
        attacks = [k for k in search.body.values if k.endswith(".attack")]
        raise UsageError(
            f"--input: give the inputs set at the section (e.g. --input {attacks[0] if attacks else 'NAME'}; "
            f"{desc.source}'s angles of attack: {', '.join(attacks) or 'none'})"
        )
    inputs = _inputs(search.body, args.input, args.bound)
    return BodyStabilizeSettings(
        search, inputs, controller, args.q, args.r, periods, _perturbation(search, args.perturb), noise,
        args.seed, args.json,
    )  # fmt: skip


def _inputs(body: Body, names: list[str], bounds: list[str]) -> BodyInputs:
    """``--input`` items with their ``--bound`` (by the input's name, its parameters joined by commas)."""
    from hopper_pin.control import BodyInputs

    normal = BodyInputs.parse(body, names).names
    return BodyInputs.parse(body, normal, parse_bounds(bounds, normal))


def _perturbation(search: BodyGaitSettings, items: list[str]) -> dict[str, float]:
    """``--perturb`` items: section coordinate -> offset, checked against the search's section."""
    from hopper_pin.errors import InputError
    from hopper_pin.gaits import held_values
    from hopper_pin.hybrid import Section
    from hopper_pin.maps import BodySection

    out = held_values(items, "--perturb")
    layout = BodySection(search.body, Section.parse(search.section, search.body), frozenset(search.stance))
    for name in out:
        try:
            layout.position(name)
        except InputError as exc:
            raise UsageError(f"--perturb {name}: {exc}") from None
    return out


def run(s: BodyStabilizeSettings) -> int:
    import numpy as np

    from hopper_pin.control import GaitPlant, design_gait_law, linearize_gait, run_gait_loop
    from hopper_pin.io import body_stabilized_to_json, write

    gait, body, _, _ = body_view.recorded_gait(s.search)
    plant = GaitPlant(body, gait, s.inputs, s.search.rtol, s.search.atol, s.search.backend)
    lin = linearize_gait(plant)
    law = design_gait_law(lin, s.controller, s.q, s.r)
    start = np.zeros(len(gait.x))
    for name, value in s.perturbation.items():
        start[gait.names.index(name)] = value
    result = run_gait_loop(plant, lin, law.K, s.periods, perturbation=start, noise=s.noise, seed=s.seed)
    _report(body, gait, lin, law, result, s)
    if s.json:
        disturbance = {"perturbation": dict(s.perturbation), "measurement_noise": s.noise, "seed": s.seed}
        write(s.json, body_stabilized_to_json(body, gait, lin, law, result, disturbance))
    return 0 if result.fall is None else 1


def _moduli(values, family: bool = False) -> str:
    """The moduli, the one nearest 1 marked as the energy family's where ``family``."""
    import numpy as np

    values = list(values)
    mark = int(np.argmin([abs(v - 1.0) for v in values])) if family and values else -1
    return ", ".join(
        f"{abs(v):.4g}" + (" (the energy family)" if i == mark else "") for i, v in enumerate(values)
    )


def _report(body: Body, gait: BodyGait, lin: BodyLinearization, law: BodyDesign, run: BodyRun,
            s: BodyStabilizeSettings) -> None:  # fmt: skip
    """The run's short report on stdout."""
    import numpy as np

    held = ", ".join(f"{n} = {gait.x[gait.names.index(n)]:.6g}" for n in gait.fixed if n in gait.names)
    print(f"{body.name}: the {gait.gait_name} on the section {gait.section}"
          + (f" ({held})" if held else "") + f", energy {gait.energy:.6g} J")  # fmt: skip
    units = [_unit(body, name) for name in lin.inputs.names]
    print("  inputs at the gait: " + ", ".join(
        f"{n} = {u:.6g}{w} (bounds {lo:.4g} to {hi:.4g})"
        for n, u, w, (lo, hi) in zip(lin.inputs.names, lin.u, units, lin.inputs.bounds)))  # fmt: skip
    trivial = f"; {lin.trivial} trivial (the section's own) apart" if lin.trivial else ""
    opened = lin.multipliers[: len(lin.multipliers) - lin.trivial]  # largest first: the trivial last
    print(f"  open-loop multipliers |mu|: {_moduli(opened, lin.family)}{trivial}")
    left = (
        "; the family's 1 left alone: a change of energy moves the gait along its family"
        if lin.family
        else ""
    )
    print(f"  {law.controllability.message} (the {lin.V.shape[1]} controlled directions{left})")
    closed = list(law.controlled)
    if lin.family:
        closed.append(law.multipliers[int(np.argmin(np.abs(law.multipliers - 1.0)))])
    closed.sort(key=lambda m: -abs(m))
    print(f"  {law.kind}: closed-loop multipliers |mu| (A - B K): {_moduli(closed, lin.family)}{trivial}; "
          f"spectral radius {law.spectral_radius:.4g}" + (" without the family's 1" if lin.family else ""))  # fmt: skip
    given = ", ".join(f"{k}={v:g}" for k, v in s.perturbation.items()) or "none"
    print(f"  {run.survived} of {run.periods} periods (perturbation {given}, measurement noise {s.noise:g}, "
          f"seed {s.seed})" + (f"; fell in period {run.fall_period}: {run.fall} ({run.fall_message})"
                               if run.fall else ""))  # fmt: skip
    print(f"  deviation from the gait: max {run.deviation.max():.3g}, RMS {run.rms_deviation:.3g}, at the end "
          f"{run.deviation[-1]:.3g} (each coordinate in its unit)")  # fmt: skip
    print("  inputs: " + "; ".join(
        f"{n} RMS change {rms:.3g}{w}, from {lo:.6g} to {hi:.6g}"
        for n, rms, w, (lo, hi) in zip(lin.inputs.names, run.rms_input, units, run.input_range))
        + f"; {run.clipped} period(s) at a bound")  # fmt: skip
    if len(run.energies):
        print(f"  energy per period: at the section {np.mean(run.energies):.6g} J (max |E - E*| "
              f"{np.abs(run.energies - lin.energy).max():.2g} J); setting the inputs adds {np.mean(run.input_work):.3g} J "
              f"(max |.| {np.abs(run.input_work).max():.2g} J); the impacts {np.mean(run.impact_loss):.4g} J")  # fmt: skip


def _unit(body: Body, name: str) -> str:
    unit = body.parameters[name.split(",")[0]].unit
    return "" if unit in ("", "by law") else f" {unit}"

"""``hopper find-gait`` on a body with several feet: its settings, read from the options and the
file's stored start, and its run."""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hopper_pin.cli.common import (
    NoResult,
    UsageError,
    check_shared,
    overrides,
    pool,
    positive,
    progress_bar,
    workers,
)
from hopper_pin.errors import InputError
from hopper_pin.settings import BODY_MAX_MISMATCH, MAX_SCAN_POINTS, MAX_SPEED, SCAN_POINTS, NewtonOptions

if TYPE_CHECKING:
    import numpy as np

    from hopper_pin.model import Body


MAX_ITER = 1000
"""Newton iterations a body's search may be given (each costs a Jacobian of central differences)."""


@dataclass(frozen=True)
class BodyGaitSettings:
    """What ``hopper find-gait`` searches on a body: the robot, the section and its contact mode,
    the map (symmetry, contact model), the start, the coordinates held fixed and Newton's settings
    (``hopper_pin.gaits.find_body_gait``'s arguments)."""

    body: Body
    section: str
    stance: frozenset[str] | None
    symmetry: str | None
    contact: str
    guess: np.ndarray | None
    fix: Mapping[str, float]
    free: str | None
    rtol: float
    atol: float
    solver: NewtonOptions
    monodromy: bool
    method: str
    max_mismatch: float
    json: str | None
    backend: str | None = None
    origin: str = "guess"
    """``guess``, ``stored`` or ``scan`` (``gaits.SearchStart.origin``)."""
    scan_points: int = SCAN_POINTS
    workers: int = 1
    quiet: bool = True


def _stance(text: str, body: Body) -> frozenset[str]:
    feet = frozenset(f.strip() for f in text.split(",") if f.strip())
    unknown = sorted(feet - set(body.foot_names))
    if unknown:
        raise UsageError(f"--stance: {unknown[0]!r} is not a foot; the feet are {', '.join(body.foot_names)}")
    return feet


def stance_and_fix(args: argparse.Namespace, body: Body) -> tuple[frozenset[str] | None, dict[str, float]]:
    """``--stance`` and ``--fix`` (with ``--speed`` as ``xdot``), checked against the body."""
    from hopper_pin.gaits import held_values

    fix = held_values(args.fix, "--fix")
    if getattr(args, "speed", None) is not None:
        if not abs(args.speed) <= MAX_SPEED:
            raise UsageError(
                f"--speed: expected a forward speed of at most {MAX_SPEED:g} m/s in size, got {args.speed:g}"
            )
        if "xdot" in fix and fix["xdot"] != args.speed:
            raise UsageError(
                f"--speed {args.speed:g}, --fix xdot={fix['xdot']:g}: two forward speeds; give one"
            )
        fix["xdot"] = args.speed
    return (None if args.stance is None else _stance(args.stance, body)), fix


def body_search(args: argparse.Namespace, body: Body, required: bool = True):
    """Where the search starts: ``--guess`` (a section state, or a ``find-gait --json`` result of a
    body, whose section, feet, symmetry and held coordinates the options given replace), the
    file's stored start filling what is left (none, where not ``required``: a scan's to find)."""
    from hopper_pin.gaits import search_start
    from hopper_pin.io import body_start_from_json, read_json

    stance, fix = stance_and_fix(args, body)
    section, symmetry, guess = args.section, args.symmetry, args.guess
    try:
        if guess is not None and (Path(guess).is_file() or guess.endswith(".json") or os.sep in guess):
            _, stored = body_start_from_json(read_json(guess, "--guess"), f"--guess {guess}", body)
            section, symmetry = section or stored.section, symmetry or stored.symmetry
            stance = stored.mode if stance is None else stance
            fix = {**stored.fix, **fix}
            guess = ",".join(repr(float(v)) for v in stored.guess)
        return search_start(body, section, stance, symmetry, fix, guess, required)
    except InputError as exc:
        raise UsageError(str(exc)) from None


def settings(args: argparse.Namespace, desc) -> BodyGaitSettings:
    """The body's search from the options, the file's stored start filling what they leave out."""
    from hopper_pin.model import body_from_description

    if len(args.free) > 1:
        raise UsageError(f"--free: a body's search takes one free parameter, got {len(args.free)}")
    bound = BODY_MAX_MISMATCH if args.max_speed_mismatch is None else args.max_speed_mismatch
    if not (bound >= 0 and math.isfinite(bound)):
        raise UsageError(f"--max-speed-mismatch: expected a number >= 0, got {bound}")
    maps = check_shared(args, body=True)
    if not 1 <= args.scan_points <= MAX_SCAN_POINTS:
        raise UsageError(
            f"--scan-points: expected a whole number from 1 to {MAX_SCAN_POINTS}, got {args.scan_points}"
        )
    for name in ("tol", "eps"):
        positive(f"--{name}", getattr(args, name))
    if not 0 < args.rho <= 1:
        raise UsageError(f"--rho: expected 0 < rho <= 1, got {args.rho}")
    if not 1 <= args.max_iter <= MAX_ITER:
        raise UsageError(f"--max-iter: expected a whole number from 1 to {MAX_ITER}, got {args.max_iter}")
    body = body_from_description(desc, overrides(args.set))
    free = args.free[0] if args.free else None
    if free is not None:
        body.value(free)
    start = body_search(args, body, required=False)
    return BodyGaitSettings(
        body, start.section, start.mode, start.symmetry, args.contact or "unilateral", start.guess, start.fix, free,
        maps.rtol, maps.atol, NewtonOptions(args.rho, args.tol, args.max_iter, args.eps), args.analysis != "fixed_point",
        args.monodromy, bound, args.json, maps.body_backend, start.origin, args.scan_points, workers(args.workers),
        args.quiet,
    )  # fmt: skip


def gait(s: BodyGaitSettings, monodromy: bool | None = None):
    """The search of ``s`` (``hopper_pin.gaits.search_body_gait``: from its start, by a scan where
    it has none or that finds no cycle, on ``s.workers`` with a progress bar unless quiet), with
    the monodromy where ``monodromy`` (None: as ``s`` says)."""
    from hopper_pin.gaits import NoStart, SearchStart, search_body_gait

    start = SearchStart(s.section, s.stance, s.symmetry, s.fix, s.guess, s.origin)
    scans = s.origin != "guess"  # a pool and a progress bar only where a scan may run
    with pool(s.workers if scans else 1) as executor, progress_bar(s.quiet or not scans, "scan") as progress:
        try:
            return search_body_gait(
                s.body, start, points=s.scan_points, executor=executor, progress=progress, free=s.free,
                contact=s.contact, rtol=s.rtol, atol=s.atol, newton=s.solver,
                monodromy=s.monodromy if monodromy is None else monodromy, max_mismatch=s.max_mismatch,
                method=s.method, backend=s.backend,
            )  # fmt: skip
        except NoStart as exc:
            raise NoResult(f"{s.body.name}: {exc}") from None


def run(s: BodyGaitSettings) -> int:
    from hopper_pin.io import body_gait_to_json, write
    from hopper_pin.viz import body_gait_table

    result = gait(s)
    print(body_gait_table(result, s.max_mismatch))
    if s.json:
        write(s.json, body_gait_to_json(result, s.body))
    return 0 if result.success else 1

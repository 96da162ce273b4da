"""Continuation results in and out of JSON: a branch (``branch.json``) and a labelled point on
it (``restart_<k>_<label>.json``, from which ``hopper continue --restart`` goes on)."""

from __future__ import annotations

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.continuation import BranchPoint, BranchProblem
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.io.results import strict_json
from hopper_pin.model import Hopper, HopperSpec, Varied


def branch_to_json(hopper: Hopper, problem: BranchProblem, message: str, rows: list[dict]) -> dict:
    """A branch: its rows (``continuation.branch_rows``), the robot, the parameter and how the
    continuation ended."""
    return strict_json(
        {"kind": "branch", "version": __version__, "model": hopper.name, "robot": hopper.spec.to_json(),
         "parameter": problem.parameter, "speed": problem.speed, "contact": "bilateral", "message": message,
         "points": rows}
    )  # fmt: skip


def branch_point_to_json(hopper: Hopper, problem: BranchProblem, point: BranchPoint) -> dict:
    """A labelled point of a branch with what it takes to continue from it: the robot, the
    parameter, the speed, the period (map steps) and the continuation's unknowns ``u``."""
    return {
        "kind": "branch_point",
        "version": __version__,
        "robot": hopper.spec.to_json(),
        "parameter": problem.parameter,
        "speed": problem.speed,
        "label": point.label,
        "steps": problem.steps,
        "value": point.parameter,
        "u": [float(v) for v in point.u],
        "apex": dict(zip(hopper.layout.section_names, map(float, problem.apex(point.u)))),
    }


def branch_point_from_json(data: dict, where: str) -> tuple[Hopper, str, float, np.ndarray, str, int]:
    """The hopper (rebuilt from the embedded robot, at the point's parameter value), parameter,
    speed, unknowns ``u``, label and map steps of a :func:`branch_point_to_json` object; errors
    start with ``where`` (the file)."""
    try:
        if data.get("kind") != "branch_point":
            raise ValueError("kind is not branch_point")
        hopper = HopperSpec.from_json(data["robot"]).load()
        name, speed, label = str(data["parameter"]), float(data["speed"]), str(data.get("label", ""))
        steps = int(data.get("steps", 1))
        if steps not in (1, 2):
            raise ValueError(f"steps must be 1 or 2, got {steps}")
        u = np.array(data["u"], dtype=float)
        if u.shape != (hopper.layout.section_size,) or not np.all(np.isfinite(u)):
            raise ValueError(f"u must hold {hopper.layout.section_size} finite numbers")
        hopper, _ = Varied(name).at(hopper, u[-1], speed)
    except HopperModelError as exc:
        raise InputError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"{where}: not a restart file ({type(exc).__name__}: {str(exc)[:80]})") from None
    return hopper, name, speed, u, label, steps

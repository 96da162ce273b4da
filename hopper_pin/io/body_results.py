"""A body's gait in and out of JSON (``kind: "body_gait"``, schema ``schemas/body_gait.schema.json``).

Strict JSON (a number that is not finite is null), complex numbers as ``[re, im]``, the section
state as an object keyed by coordinate name, the robot's URDF embedded with its SHA-256.
"""

from __future__ import annotations

import hashlib
import math
from typing import Any

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.gaits.body_gaits import ENERGY, BodyGait
from hopper_pin.gaits.body_starts import SearchStart
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.io.results import complex_to_json, strict_json
from hopper_pin.maps.stride_map import BodySection
from hopper_pin.model.body import Body, body_from_description
from hopper_pin.model.files import parse


def _event(e) -> dict[str, Any]:
    return {"kind": e.kind, "t": e.t, "feet": list(e.feet), "released": list(e.released),
            "feet_down_after": sorted(e.mode), "energy_change": e.energy_change}  # fmt: skip


def body_gait_to_json(g: BodyGait, body: Body) -> dict[str, Any]:
    """The gait ``g`` of ``body`` as a JSON object (plain types only)."""
    return strict_json({
        "kind": "body_gait",
        "version": __version__,
        "robot": body.spec,
        "section": g.section,
        "feet_down": list(g.mode),
        "symmetry": g.symmetry,
        "map": "half stride and relabeling" if g.symmetry else "full stride",
        "contact": g.contact,
        "fixed": list(g.fixed),
        "parameters": dict(g.parameters),
        "success": g.success,
        "status": g.status,
        "message": g.message,
        "nit": g.nit,
        "nfev": g.nfev,
        "residuals": list(g.residuals),
        "closure": g.closure,
        "state": dict(zip(g.names, (float(v) for v in g.x))),
        "units": dict(zip(g.names, g.units)),
        "monodromy": None if g.monodromy is None else g.monodromy.tolist(),
        "monodromy_method": g.method,
        "multipliers": None if g.multipliers is None else complex_to_json(g.multipliers),
        "trivial_multipliers": g.trivial,
        "stable": g.stable,
        "period": g.period,
        "energy": g.energy,
        "impact_loss": g.impact_loss,
        "gait": g.gait_name,
        "footfalls": None if g.footfalls is None else g.footfalls.to_json(),
        "events": [] if g.stride is None else [_event(e) for e in g.stride.events],
        "origin": g.origin,
        "scanned": g.scanned,
        "tried": [dict(t) for t in g.tried],
    })  # fmt: skip


def body_branch_to_json(body: Body, problem, message: str, rows: list[dict]) -> dict[str, Any]:
    """A body's branch (``kind: "body_branch"``): the robot, the parameter, the section and map,
    the continuation's message and the rows of ``continuation.body_branch_rows``."""
    return strict_json({
        "kind": "body_branch",
        "version": __version__,
        "robot": body.spec,
        "parameter": problem.parameter,
        "section": str(problem.section),
        "feet_down": sorted(problem.mode),
        "symmetry": None if problem.symmetry is None else str(problem.symmetry),
        "fixed": list(problem.equations.names),
        "message": message,
        "rows": rows,
    })  # fmt: skip


def _finite(x: object, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise InputError(f"{where}: expected a finite number, got {str(x)[:40]!r}")
    return float(x)


def _strings(x: object, where: str) -> list[str]:
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        raise InputError(f"{where}: expected a list of names")
    return list(x)


def body_robot_from_json(robot: object, where: str) -> Body:
    """The body a result file embeds (its URDF checked against its SHA-256; no xacro runs, no
    other file is read)."""
    if (
        not isinstance(robot, dict)
        or not isinstance(robot.get("urdf"), str)
        or not isinstance(robot.get("sha256"), str)
    ):
        raise InputError(f"{where}: robot: expected the embedded urdf and its sha256")
    if hashlib.sha256(robot["urdf"].encode()).hexdigest() != robot["sha256"]:
        raise InputError(f"{where}: robot: the urdf does not match its sha256")
    overrides = robot.get("overrides", {})
    if not isinstance(overrides, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in overrides.items()
    ):
        raise InputError(f"{where}: robot.overrides: expected names and values as text")
    try:
        desc = parse(robot["urdf"], f"{where} (robot)", str(robot.get("name", "body")))
        return body_from_description(desc, overrides)
    except HopperModelError as exc:
        raise InputError(str(exc)) from None


def _same_robot(own: Body, body: Body, found: object, where: str) -> None:
    """InputError unless the result's robot (its file, overrides and found parameters) is ``body``."""
    if own.description.sha256 != body.description.sha256:
        raise InputError(f"{where}: the result is of another robot file ({own.source}), not {body.source}")
    values = dict(own.values)
    if isinstance(found, dict):
        values.update({k: v for k, v in found.items() if k in values})
    differ = [k for k, v in values.items() if v != body.values.get(k)]
    if differ:
        words = ", ".join(f"{k}={values[k]}" for k in differ[:4])
        raise InputError(f"{where}: the result holds at other parameters ({words}); give them with --set")


def body_start_from_json(data: dict, where: str, body: Body | None = None) -> tuple[Body, SearchStart]:
    """The body and the search start of a ``body_gait`` result: its section, feet down, symmetry,
    held coordinates and state. With ``body`` the result must be of it (the same file, overrides
    and found parameters). Strict: InputError naming ``where`` and the field that is missing or
    malformed."""
    if data.get("kind") != "body_gait":
        raise InputError(
            f"{where}: not a body's gait (kind {str(data.get('kind'))[:40]!r}, expected body_gait)"
        )
    own = body_robot_from_json(data.get("robot"), where)
    if body is None:
        body = own
    else:
        _same_robot(own, body, data.get("parameters"), where)
    try:
        section = Section.parse(str(data.get("section")), body, f"{where}: section")
        mode = frozenset(_strings(data.get("feet_down"), f"{where}: feet_down"))
        symmetry = data.get("symmetry")
        if symmetry is not None:
            Symmetry.parse(str(symmetry), body, f"{where}: symmetry")
        layout = BodySection(body, section, mode)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    state = data.get("state")
    if not isinstance(state, dict) or sorted(state) != sorted(layout.names):
        raise InputError(f"{where}: state: expected the coordinates {', '.join(layout.names)}")
    x = np.array([_finite(state[n], f"{where}: state.{n}") for n in layout.names])
    fix = {}
    for name in _strings(data.get("fixed"), f"{where}: fixed"):
        if name == ENERGY:
            fix[name] = _finite(data.get("energy"), f"{where}: energy")
        elif name in layout.names:
            fix[name] = float(x[layout.position(name)])
        else:
            raise InputError(f"{where}: fixed: {name[:40]!r} is not a section coordinate")
    return body, SearchStart(str(section), mode, None if symmetry is None else str(symmetry), fix, x)

"""Every result in and out of JSON: :class:`~hopper_pin.gaits.find.GaitResult` and
:class:`~hopper_pin.hybrid.simulation.Simulation`, with round trips ``from_json(to_json(r)) == r`` up to the
parts JSON does not hold (a simulation's trajectory).

Conventions: strict JSON (no NaN or Infinity: a number that is not finite is written as null);
complex numbers as ``[re, im]``; states as objects keyed by coordinate name where they are one
state, as arrays in ``apex_names`` / ``state_names`` order where they are many. Each file has a
``kind`` (``"gait_result"``, ``"simulation"``) and the hopper-pin ``version``; its schema is
``hopper_pin/io/schemas/<kind>.schema.json``. Reading never runs code: files are size-limited,
parsed by :mod:`json`, and a malformed or too deeply nested one raises :class:`InputError`.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.errors import InputError
from hopper_pin.gaits.analysis import CycleMeasures, Eigenvalues
from hopper_pin.gaits.find import FixedPoint, GaitResult
from hopper_pin.gaits.newton_method import NewtonResult, NewtonStatus
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, PhaseName
from hopper_pin.hybrid.simulation import Simulation, Step, Work
from hopper_pin.maps.poincare import Monodromy
from hopper_pin.model.hopper import HopperSpec
from hopper_pin.settings import SURVIVAL_CAP

MAX_RESULT_BYTES = 50_000_000
KINDS = ("gait_result", "simulation", "branch", "branch_point", "body_gait", "body_branch", "body_stabilized")
SCHEMAS = Path(__file__).parent / "schemas"


def complex_to_json(values) -> list[list[float]]:
    """Complex numbers as ``[re, im]`` pairs."""
    return [[float(np.real(v)), float(np.imag(v))] for v in values]


def complex_from_json(items) -> np.ndarray:
    """``[re, im]`` pairs (or plain numbers, as files of version 0.2 wrote real ones) to complex."""
    return np.array([complex(*v) if isinstance(v, list) else complex(v) for v in items])


def strict_json(x: Any) -> Any:
    """``x`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: strict_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [strict_json(v) for v in x]
    if isinstance(x, np.ndarray):
        return strict_json(x.tolist())
    if isinstance(x, np.generic):
        return strict_json(x.item())
    return x


def _matrix(x) -> np.ndarray | None:
    return None if x is None else np.array(x, dtype=float)


def _number(x) -> float:
    return float("nan") if x is None else float(x)


# ---------------------------------------------------------------- GaitResult


def _monodromy_json(m: Monodromy) -> dict:
    return {
        "status": m.status,
        "message": m.message,
        "method": m.method,
        "matrix": m.matrix,
        "parameters": list(m.parameters),
        "parameter_jacobian": m.parameter_jacobian,
        "error": m.error,
        "evaluations": m.evaluations,
        "steps": list(m.steps),
        "check": m.check,
        "fall": None if m.fall is None else _fall_json(m.fall),
    }


def _monodromy_from(d) -> Monodromy | None:
    if d is None:
        return None
    if isinstance(d, list):  # version 0.2: the bare matrix
        return Monodromy(np.array(d, dtype=float), None, (), "fd", None, 0)
    return Monodromy(
        _matrix(d["matrix"]),
        _matrix(d["parameter_jacobian"]),
        tuple(d["parameters"]),
        str(d["method"]),
        None if d["error"] is None else float(d["error"]),
        int(d["evaluations"]),
        tuple(float(s) for s in d["steps"]),
        _matrix(d["check"]),
        str(d["status"]),
        str(d["message"]),
        None if d["fall"] is None else _fall_from(d["fall"]),
    )


def _fixed_point_json(fp: FixedPoint) -> dict:
    e, m = fp.eigen, fp.measures
    return {
        "apex": dict(zip(fp.names, map(float, fp.apex))),
        "full_state": dict(zip(fp.state_names, map(float, fp.full_state))),
        "free_parameters": fp.parameters,
        "free_parameter_change": dict(fp.parameter_change),
        "newton": {
            "status": str(fp.newton.status),
            "message": fp.newton.message,
            "nit": fp.newton.nit,
            "nfev": fp.newton.nfev,
            "residuals": list(fp.newton.residuals),
            "rho": list(fp.newton.steps),
            "jacobian": fp.newton.jacobian,
        },
        "residual_check": fp.residual_check,
        "passive": fp.passive,
        "speed_mismatch": fp.speed_mismatch,
        "energy_change": fp.energy_change,
        "monodromy": None if fp.monodromy is None else _monodromy_json(fp.monodromy),
        "eigenvalues": None if e is None else complex_to_json(e.values),
        "eigenvalue_errors": None if e is None else list(e.errors),
        "energy_eigenvalue_index": None if e is None else e.energy_index,
        "energy_eigenvector_alignment": None if e is None else e.energy_alignment,
        "stable": None if e is None else e.stable,
        "cycle": None if m is None else asdict(m),
        "grf_negative": None if m is None else bool(m.min_grf_z < 0),
        "steps_survived": fp.steps_survived,
        "survival_cap": SURVIVAL_CAP,
        "fall_reason": None if fp.fall_reason is None else str(fp.fall_reason),
    }


def _fixed_point_from(d: dict, names: tuple[str, ...], state_names: tuple[str, ...], fixed) -> FixedPoint:
    nw = d["newton"]
    apex = np.array([d["apex"][n] for n in names], dtype=float)
    params = {k: float(v) for k, v in d["free_parameters"].items()}
    free = [i for i, n in enumerate(names) if n not in fixed]
    newton = NewtonResult(
        np.concatenate((apex[free], list(params.values()))),
        nw["status"] == "converged",
        NewtonStatus(nw["status"]),
        str(nw["message"]),
        int(nw["nit"]),
        int(nw["nfev"]),
        tuple(map(float, nw["residuals"])),
        tuple(map(float, nw["rho"])),
        _matrix(nw.get("jacobian")),
    )
    eigen = None
    if d.get("eigenvalues") is not None:
        eigen = Eigenvalues(
            complex_from_json(d["eigenvalues"]),
            np.array(d["eigenvalue_errors"], dtype=float),
            int(d["energy_eigenvalue_index"]),
            float(d["energy_eigenvector_alignment"]),
        )
    cycle = d.get("cycle")
    old = cycle or {}  # version 0.2 kept the mismatch and the change in the cycle's measures
    return FixedPoint(
        apex=apex,
        parameters=params,
        newton=newton,
        residual_check=_number(d["residual_check"]),
        speed_mismatch=_number(d.get("speed_mismatch", old.get("speed_mismatch"))),
        energy_change=_number(d.get("energy_change", old.get("energy_change"))),
        passive=None if d.get("passive") is None else bool(d["passive"]),
        full_state=np.array([d["full_state"][n] for n in state_names], dtype=float),
        names=names,
        state_names=state_names,
        monodromy=_monodromy_from(d.get("monodromy")),
        eigen=eigen,
        measures=None if cycle is None else CycleMeasures(**{k: _number(v) for k, v in cycle.items()}),
        steps_survived=None if d.get("steps_survived") is None else int(d["steps_survived"]),
        fall_reason=None if d.get("fall_reason") is None else FallReason(d["fall_reason"]),
        parameter_change={
            str(k): None if v is None else _number(v)
            for k, v in (d.get("free_parameter_change") or {}).items()
        },
    )


def gait_result_to_json(result: GaitResult) -> dict:
    """The JSON object of a :class:`GaitResult` (schema ``gait_result.schema.json``)."""
    best = result.best
    return strict_json(
        {
            "kind": "gait_result",
            "version": result.version or __version__,
            "model": result.model,
            "source": result.source,
            "robot": result.robot,
            "success": result.success,
            "status": result.status,
            "message": result.message,
            "x": None if best is None else dict(zip(best.names, map(float, best.apex))),
            "nit": result.nit,
            "nfev": result.nfev,
            "residuals": list(result.residuals),
            "monodromy": result.monodromy,
            "parameters": result.parameters,
            "units": result.units,
            "state_units": result.state_units,
            "settings": result.settings,
            "fixed_points": [_fixed_point_json(fp) for fp in result.fixed_points],
            "tried": result.tried,
        }
    )


def gait_result_from_json(data: dict, hopper=None) -> GaitResult:
    """A :class:`GaitResult` from its JSON object. The coordinate names come from the embedded
    robot (or from ``hopper`` when given), so no file other than this one is read."""
    try:
        if hopper is None:
            hopper = HopperSpec.from_json(data["robot"]).load()
        names, state_names = hopper.layout.section_names, hopper.layout.names
        fixed = set(data["settings"].get("fixed", {"xdot": None}))
        fps = [_fixed_point_from(d, names, state_names, fixed) for d in data["fixed_points"]]
        return GaitResult(
            bool(data["success"]),
            data["status"],
            str(data["message"]),
            str(data["model"]),
            str(data["source"]),
            dict(data["parameters"]),
            dict(data["settings"]),
            fps,
            list(data["tried"]),
            dict(data["robot"]),
            dict(data.get("units", {})),
            str(data.get("version", "")),
            dict(data.get("state_units", {})),
        )
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"not a gait result ({type(exc).__name__}: {str(exc)[:80]})") from None


# ---------------------------------------------------------------- Simulation


def _fall_json(f: Fall) -> dict:
    return {"reason": str(f.reason), "t": f.t, "phase": str(f.phase), "message": f.message, "state": f.state}


def _fall_from(d: dict) -> Fall:
    return Fall(
        FallReason(d["reason"]),
        float(d["t"]),
        PhaseName(d["phase"]),
        str(d["message"]),
        np.array(d.get("state") or [], dtype=float),
    )


def _event_json(e: Event) -> dict:
    return {
        "kind": str(e.kind),
        "t": e.t,
        "before": e.before,
        "after": e.after,
        "energy_before": e.energy_before,
        "energy_after": e.energy_after,
        "impulse": e.impulse,
    }


def _event_from(d: dict) -> Event:
    return Event(
        EventKind(d["kind"]),
        float(d["t"]),
        np.array(d["before"], dtype=float),
        np.array(d["after"], dtype=float),
        float(d["energy_before"]),
        float(d["energy_after"]),
        _matrix(d["impulse"]),
    )


def simulation_to_json(sim: Simulation, hopper=None, settings: dict | None = None) -> dict:
    """The JSON object of a :class:`Simulation` (schema ``simulation.schema.json``); with
    ``hopper`` it embeds the robot, its parameters and the coordinate names."""
    index = {id(e): i for i, e in enumerate(sim.events)}
    steps = [
        {
            "events": [index[id(s.touchdown)], index[id(s.liftoff)], index[id(s.apex)]],
            "apex_before": s.apex_before,
            "apex_after": s.apex_after,
            "impact_loss": s.impact_loss,
            "liftoff_loss": s.liftoff_loss,
            "flight_time": s.flight_time,
            "stance_time": s.stance_time,
            "min_leg_length": s.min_leg_length,
            "min_grf_z": s.min_grf_z,
            "negative_grf_time": s.negative_grf_time,
            "inputs": s.inputs,
            "injected": s.injected,
            "work": [{"timing": w.timing, "parameter": w.parameter, "joules": w.joules} for w in s.work],
            "start_grf_z": s.start_grf_z,
            "start_energy": s.start_energy,
        }
        for s in sim.steps
    ]
    out = {"kind": "simulation", "version": __version__}
    if hopper is not None:
        out.update(
            model=hopper.name,
            source=hopper.source,
            robot=hopper.spec.to_json(),
            parameters=dict(hopper.values),
            units=hopper.units,
            apex_names=list(hopper.layout.section_names),
            state_names=list(hopper.layout.names),
        )
    out.update(
        settings=settings or {},
        success=sim.success,
        message=sim.message,
        steps_requested=sim.steps_requested,
        nfev=sim.nfev,
        apexes=sim.apexes,
        steps=steps,
        events=[_event_json(e) for e in sim.events],
        fall=None if sim.fall is None else _fall_json(sim.fall),
    )
    return strict_json(out)


def _number_or_none(value) -> float | None:
    return None if value is None else float(value)


def _work_from(step: dict) -> tuple[Work, ...]:
    """A step's inputs' work; a file written before the work was kept per input has only the net
    ``injected`` (at touchdown and the bottom), kept as one entry of no parameter."""
    if "work" in step:
        return tuple(Work(str(w["timing"]), str(w["parameter"]), float(w["joules"])) for w in step["work"])
    injected = float(step.get("injected", 0.0))
    return (Work("touchdown", "(not kept per input)", injected),) if injected else ()


def simulation_from_json(data: dict) -> Simulation:
    """A :class:`Simulation` from its JSON object (without the trajectory, which is not stored)."""
    try:
        events = [_event_from(e) for e in data["events"]]
        steps = []
        for s in data["steps"]:
            td, lo, ap = (events[int(i)] for i in s["events"])
            steps.append(
                Step(
                    np.array(s["apex_before"], dtype=float),
                    np.array(s["apex_after"], dtype=float),
                    td,
                    lo,
                    ap,
                    float(s["flight_time"]),
                    float(s["stance_time"]),
                    float(s["min_leg_length"]),
                    None if s["min_grf_z"] is None else float(s["min_grf_z"]),
                    None if s["negative_grf_time"] is None else float(s["negative_grf_time"]),
                    {k: float(v) for k, v in s["inputs"].items()},
                    _number_or_none(s.get("start_grf_z")),
                    _work_from(s),
                    _number_or_none(s.get("start_energy")),
                )
            )
        return Simulation(
            [np.array(a, dtype=float) for a in data["apexes"]],
            steps,
            events,
            None if data["fall"] is None else _fall_from(data["fall"]),
            None,
            int(data["nfev"]),
            int(data["steps_requested"]),
        )
    except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(f"not a simulation ({type(exc).__name__}: {str(exc)[:80]})") from None


# ---------------------------------------------------------------- files


def write(path: str | Path, payload: dict) -> Path:
    """Write a result's JSON object to ``path`` (strict JSON, indented)."""
    path = Path(path)
    path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    return path


def check_writable(path: str | Path, option: str = "--json") -> None:
    """InputError naming ``option`` unless a file can be created at ``path`` (checked before
    long work, so that a result is not lost at the end)."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise InputError(f"{option} {path}: is a folder; expected a file name")
    if not parent.is_dir():
        raise InputError(f"{option} {path}: no such folder {parent}")
    if not os.access(parent, os.W_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise InputError(f"{option} {path}: not writable")


def read_json(path: str | Path, option: str = "--result") -> dict:
    """A result file's JSON object; InputError naming ``option`` and the file when it is missing,
    too large (over 50 MB), not JSON, too deeply nested, or not a hopper-pin result."""
    p = Path(path)
    try:
        if not p.is_file():
            raise InputError(f"{option} {path}: no such file")
        if p.stat().st_size > MAX_RESULT_BYTES:
            raise InputError(
                f"{option} {path}: larger than {MAX_RESULT_BYTES // 1_000_000} MB; not a result file"
            )
        data = json.loads(p.read_bytes())
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot read: {exc.strerror or exc}") from None
    except RecursionError:
        raise InputError(f"{option} {path}: JSON nested too deeply; not a result file") from None
    except (UnicodeDecodeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"{option} {path}: not JSON ({str(exc)[:80]})") from None
    if not isinstance(data, dict) or data.get("kind", "gait_result") not in KINDS:
        raise InputError(
            f"{option} {path}: not a hopper-pin result (expected an object with kind in {KINDS})"
        )
    return data


def write_table(
    rows: list[dict], base: str | Path, formats: tuple[str, ...] = ("csv", "parquet")
) -> list[Path]:
    """A tidy table, one row per dict (the columns: every key, in order of appearance), as
    ``base.csv`` and ``base.parquet`` (Parquet needs pyarrow: ``pip install 'hopper-pin[tables]'``;
    without it a note goes to stderr and no Parquet file is written)."""

    written = []
    keys = list(dict.fromkeys(k for r in rows for k in r))
    if "csv" in formats:
        path = Path(f"{base}.csv")
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
        written.append(path)
    if "parquet" in formats:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            print(f"note: no {base}.parquet (pip install 'hopper-pin[tables]' for pyarrow)", file=sys.stderr)
        else:
            path = Path(f"{base}.parquet")
            pq.write_table(pa.Table.from_pylist([{k: r.get(k) for k in keys} for r in rows]), path)
            written.append(path)
    return written

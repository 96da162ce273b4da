"""A body's gait under step-to-step feedback (``hopper stabilize --urdf BODY --json``) as JSON,
``kind: "body_stabilized"``: the robot embedded, the gait, the inputs, the linearization and the
law, and what the closed-loop run did.

Strict JSON (a number that is not finite is null), complex numbers as ``[re, im]``, section
states as lists in the order of ``gait.names`` (units in ``gait.units``), inputs in their
parameters' units, energies in J.
"""

from __future__ import annotations

from typing import Any

from hopper_pin._version import __version__
from hopper_pin.control import BodyDesign, BodyLinearization, BodyRun
from hopper_pin.gaits import BodyGait
from hopper_pin.io.results import complex_to_json, strict_json
from hopper_pin.model import Body


def _gait(g: BodyGait) -> dict[str, Any]:
    return {
        "section": g.section, "feet_down": list(g.mode), "symmetry": g.symmetry, "contact": g.contact,
        "fixed": list(g.fixed), "names": list(g.names), "units": list(g.units), "state": g.x.tolist(),
        "closure": g.closure, "energy": g.energy, "period": g.period, "gait": g.gait_name,
        "conservative": g.conservative,
    }  # fmt: skip


def _run(run: BodyRun, lin: BodyLinearization) -> dict[str, Any]:
    names = lin.inputs.names
    return {
        "periods": run.periods, "survived": run.survived, "fall": run.fall, "fall_period": run.fall_period,
        "fall_message": run.fall_message, "states": run.states.tolist(), "inputs": run.inputs.tolist(),
        "clipped": run.clipped, "max_deviation": float(run.deviation.max()), "rms_deviation": run.rms_deviation,
        "final_deviation": float(run.deviation[-1]),
        "rms_input": dict(zip(names, run.rms_input.tolist())),
        "input_range": {n: list(r) for n, r in zip(names, run.input_range.tolist())},
        "energies": run.energies.tolist(), "input_work": run.input_work.tolist(),
        "impact_loss": run.impact_loss.tolist(),
    }  # fmt: skip


def body_stabilized_to_json(body: Body, gait: BodyGait, lin: BodyLinearization, law: BodyDesign, run: BodyRun,
                            disturbance: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """The closed-loop run ``run`` of ``law`` about ``gait`` of ``body`` (linearized as ``lin``)
    as a JSON object; ``disturbance`` says what the run was given (its ``perturbation`` by
    section coordinate, the ``measurement_noise`` standard deviation in section units: m, rad,
    m/s, rad/s, and the ``seed``)."""
    return strict_json({
        "kind": "body_stabilized",
        "version": __version__,
        "robot": body.spec,
        "gait": _gait(gait),
        "inputs": {"names": list(lin.inputs.names), "nominal": lin.u.tolist(),
                   "bounds": [list(b) for b in lin.inputs.bounds]},
        "controller": law.kind,
        "q": law.q,
        "r": law.r,
        "A": lin.A.tolist(),
        "B": lin.B.tolist(),
        "K": law.K.tolist(),
        "controlled_basis": lin.V.tolist(),
        "family": lin.family,
        "trivial_multipliers": lin.trivial,
        "open_loop_multipliers": complex_to_json(lin.multipliers),
        "closed_loop_multipliers": complex_to_json(law.multipliers),
        "controlled_multipliers": complex_to_json(law.controlled),
        "spectral_radius": law.spectral_radius,
        "controllability": law.controllability.message,
        "disturbance": dict(disturbance),
        "run": _run(run, lin),
    })  # fmt: skip

"""A closed-loop run (``hopper stabilize --json``) as JSON: the robot, the law, the cycle, the
ground and what the run did."""

from __future__ import annotations

import numpy as np

from hopper_pin.control import ClosedLoopRun, StepInputs, StepLinearization
from hopper_pin.io.results import strict_json
from hopper_pin.model import Hopper


def stabilize_to_json(
    hopper: Hopper,
    controller: str,
    inputs: StepInputs,
    lin: StepLinearization,
    law,
    K: np.ndarray,
    q: float,
    r: float,
    run: ClosedLoopRun,
    robustness: dict[str, float],
) -> dict:
    """The run of ``law`` (gain ``K``, weights ``q`` and ``r`` times the identity) about the cycle
    of ``lin``; ``robustness`` the largest steps recovered (m) and the basin fraction, if measured,
    and the controlled cycle's own least starting force (``cycle_start_grf_z``, N).
    What the run assumed (``contact``, ``preview``, ``sensor_noise``) comes first; each input's
    account is in its own unit (``rms_change``) and in J (its work); ``rms_input`` sums every
    input's unit and is kept for comparison with earlier files only."""
    updates = [
        {"at": u.timing, "inputs": [inputs.names[i] for i in u.rest], "state": u.y.tolist(),
         "K_state": u.K_y.tolist(), "K_set": u.K_set.tolist()}
        for u in getattr(law, "updates", ())
    ]  # fmt: skip
    return strict_json(
        {
            "kind": "stabilize", "model": hopper.name, "robot": hopper.spec.to_json(), "controller": controller,
            "inputs": list(inputs.names), "cycle": {"apex": lin.cycle.x.tolist(), "u": lin.cycle.u.tolist()},
            "K": K.tolist(), "q": q, "r": r, "updates": updates,
            "contact": run.conditions.contact, "preview": run.conditions.preview,
            "sensor_noise": run.conditions.sensor_noise, "sensor_seed": run.conditions.seed,
            "survived": run.survived, "hops": run.hops, "fall": run.fall,
            "pulling_hops": run.pulling_hops, "start_grf_z": run.start_grf_z.tolist(),
            "rms_deviation": run.rms_deviation, "rms_input": run.rms_input,
            "inputs_account": [
                {"input": a.name, "rms_change": a.rms_change, "positive_work": a.positive_work,
                 "negative_work": a.negative_work, "work_per_hop": a.work.tolist()}
                for a in run.accounts
            ],
            "injected_per_hop": run.injected_per_hop, "gross_per_hop": run.gross_per_hop,
            "absorbed_per_hop": run.absorbed_per_hop, "cost_of_transport": run.cost_of_transport,
            "distance": run.distance, "mass": run.mass,
            "energy_residual": run.energy_residual.tolist(),
            "cycle_energy": run.cycle_energy, "ground": run.ground.tolist(), "apexes": run.apexes.tolist(),
            **robustness,
        }
    )  # fmt: skip

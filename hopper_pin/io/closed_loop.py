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
    of ``lin``; ``robustness`` the largest steps recovered (m) and the basin fraction, if measured."""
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
            "survived": run.survived, "hops": run.hops, "fall": run.fall,
            "rms_deviation": run.rms_deviation, "rms_input": run.rms_input, "injected_per_hop": run.injected_per_hop,
            "cycle_energy": run.cycle_energy, "ground": run.ground.tolist(), "apexes": run.apexes.tolist(),
            **robustness,
        }
    )  # fmt: skip

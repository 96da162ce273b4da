"""The frames of a run under step-to-step feedback over uneven ground, for the gait view."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hopper_pin.control import LoopConditions, design, ground_profile, linearized, run_closed_loop
from hopper_pin.model import Hopper
from hopper_pin.viz.scene import Frames, frames_from, stitch


@dataclass(frozen=True)
class StabilizedView:
    """A stabilized run to show: its frames, the CoM trace (m), the ground as one piece
    ``(x from, x to, height)`` per touchdown (m) and a one-line description."""

    frames: Frames
    trace: np.ndarray
    ground: list[tuple[float, float, float]]
    message: str


def stabilized_frames(
    hopper: Hopper,
    apex: np.ndarray,
    controller: str,
    hops: int,
    ground_noise: float,
    step_down: float,
    seed: int,
    fps: float,
    playback: float,
    backend: str | None = None,
    conditions: LoopConditions = LoopConditions(),
) -> StabilizedView | None:
    """The run from the gait at ``apex`` under ``controller`` (lqr, lqr-within or mpc) over
    ``hops`` touchdowns of a ground with noise ``ground_noise`` (m, std) and a drop of
    ``step_down`` (m) at the 10th, on the engine ``backend``, under ``conditions``; None where it
    recorded no hop."""
    lin = linearized(hopper, apex, backend=backend)
    law = design(lin, controller).law
    ground = ground_profile(hops, ground_noise, step_down, seed=seed)
    run = run_closed_loop(hopper, lin, law, ground, record=True, backend=backend, conditions=conditions)
    if not run.recorded:
        return None
    frames = stitch(
        [(frames_from(sim, dyn, fps, playback), h) for sim, dyn, h in run.recorded if sim.trajectory]
    )
    tds = list(run.touchdown_x)
    edges = (
        [tds[0] - 5.0] + [(a + b) / 2 for a, b in zip(tds, tds[1:])] + [tds[-1] + 5.0] if tds else [-5.0, 5.0]
    )
    pieces = [(edges[i], edges[i + 1], float(ground[i])) for i in range(len(edges) - 1)]
    message = (
        f"{hopper.name}: {controller.upper()} over the ground ({step_down:g} m down at the 10th touchdown, noise "
        f"{ground_noise:g} m; {conditions.label}): {len(run.touchdown_x)} of {hops} hops"
        + (f", fell: {run.fall}" if run.fall else "")
    )
    return StabilizedView(frames, frames.y[:, :2], pieces, message)

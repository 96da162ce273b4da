"""A body's gait under step-to-step feedback: map periods from the fixed point plus a
perturbation, the controller measuring the section state (plus seeded noise) and setting the
inputs there, each stride simulated with the body at those values.

The controller sees only the section state of the period that starts, nothing ahead. A stride
that falls, or ends with other feet down than the section's, is a fall (its reason and the
period's index reported); under unilateral contact (the default) a stride whose impact or start
would need the ground to pull is such a fall (``touchdown_pulls``, ``ground_pulls``).
Lengths in m, angles in rad, rates per s, energies in J; an input in its parameter's unit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hopper_pin.control.body_control import BodyLinearization, GaitPlant

if TYPE_CHECKING:
    from hopper_pin.hybrid import Stride


@dataclass(frozen=True)
class BodyRun:
    """A closed-loop run of a body's gait: ``survived`` of ``periods`` map periods, the fall
    (``fall`` its reason, ``fall_period`` the 0-based index of the period that fell,
    ``fall_message``; None where it kept going).

    ``states`` are the true section states at the start of every period reached (``survived + 1``
    rows, the first the perturbed start), ``inputs`` the inputs of every period run (the falling
    one included), ``clipped`` how many of those had an input at a bound. ``energies`` is the
    energy at the section at each period's start under its inputs, ``input_work`` what setting
    them changed it by there (J: 0 for a massless leg's angle), ``impact_loss`` each stride's
    touchdowns' energy change (J, <= 0); the latter two per period run that did not fail to start.
    """

    periods: int
    survived: int
    fall: str | None
    fall_period: int | None
    fall_message: str | None
    x: np.ndarray
    """The gait's fixed point (section state)."""
    u: np.ndarray
    """The nominal inputs."""
    states: np.ndarray
    inputs: np.ndarray
    clipped: int
    energies: np.ndarray
    input_work: np.ndarray
    impact_loss: np.ndarray

    @property
    def deviation(self) -> np.ndarray:
        """``max |s_k - s*|`` over the section coordinates (each in its own unit), per period reached."""
        return np.abs(self.states - self.x).max(axis=1)

    @property
    def rms_deviation(self) -> float:
        """RMS of ``s_k - s*`` over the periods reached and the coordinates (own units)."""
        return float(np.sqrt(np.mean((self.states - self.x) ** 2)))

    @property
    def rms_input(self) -> np.ndarray:
        """Per input, the RMS of ``u_k - u*`` over the periods run (its unit)."""
        if not len(self.inputs):
            return np.zeros(len(self.u))
        return np.sqrt(np.mean((self.inputs - self.u) ** 2, axis=0))

    @property
    def input_range(self) -> np.ndarray:
        """Per input, ``(min, max)`` of ``u_k`` over the periods run (rows: inputs)."""
        if not len(self.inputs):
            return np.column_stack((self.u, self.u))
        return np.column_stack((self.inputs.min(axis=0), self.inputs.max(axis=0)))


def run_gait_loop(plant: GaitPlant, lin: BodyLinearization, K: np.ndarray, periods: int, *,
                  perturbation: np.ndarray | None = None, noise: float = 0.0, seed: int = 0) -> BodyRun:  # fmt: skip
    """``periods`` map periods of ``plant`` under ``u_k = clip(u* - K (m_k - s*))`` (the inputs'
    bounds) from ``s_0 = s* + perturbation`` (section units: m, rad, m/s, rad/s), where the
    measurement ``m_k`` is the section state plus independent normal noise of standard deviation
    ``noise`` on every coordinate (its own unit), drawn by ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    n = len(lin.x)
    s = lin.x + (np.zeros(n) if perturbation is None else np.asarray(perturbation, dtype=float))
    states, used, energies, work, loss = [s.copy()], [], [], [], []
    previous = plant.at(plant.u)
    fall = fall_period = message = None
    for k in range(periods):
        measured = s + rng.normal(0.0, noise, n) if noise > 0 else s
        u = plant.inputs.clip(lin.u - K @ (measured - lin.x))
        used.append(u)
        P = plant.at(u)
        if P is None:
            fall, fall_period, message = (
                "input_refused",
                k,
                "the body refuses the inputs " + str(plant.inputs.values(u)),
            )
            break
        e0 = P.dyn.energy(P.start(s))
        energies.append(e0)
        work.append(e0 - previous.dyn.energy(previous.start(s)))
        stride = P.stride(s)
        loss.append(float(sum(e.energy_change for e in stride.events if e.kind == "touchdown")))
        end = P.end_state(stride)
        if end is None:
            (fall, message), fall_period = _why(stride), k
            break
        s, previous = end, P
        states.append(s.copy())
    low, high = np.array(plant.inputs.bounds).T
    inputs = np.array(used).reshape(-1, len(lin.u))
    return BodyRun(
        periods, len(states) - 1, fall, fall_period, message, lin.x.copy(), lin.u.copy(), np.array(states),
        inputs, int(np.sum(np.any((inputs <= low) | (inputs >= high), axis=1))), np.array(energies),
        np.array(work), np.array(loss),
    )  # fmt: skip


def _why(stride: Stride) -> tuple[str, str]:
    """The fall's reason and message of a stride that did not come back to the section."""
    if stride.fall is not None:
        f = stride.fall
        return f.reason, f"{f.message} at t = {f.t:.4g} s into the period"
    down = ", ".join(sorted(stride.mode1)) or "none"
    return "wrong_mode", f"the stride ends with the feet {down} down, not the section's"

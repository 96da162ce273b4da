"""Stability of a cycle (monodromy eigenvalues) and the measures of a gait report.

Speeds in m/s, energies in J, lengths in m, forces in N, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hopper_pin.dynamics.terms import Dynamics, state_energy
from hopper_pin.hybrid.simulation import Simulation
from hopper_pin.maps.poincare import central_jacobian


@dataclass(frozen=True)
class Eigenvalues:
    """Eigenvalues of ``DP``, largest magnitude first, with error estimates and the energy one.

    ``errors[i]`` is the distance of ``values[i]`` to the nearest eigenvalue of ``DP`` computed
    with a second step size. ``energy_index`` is the eigenvalue whose left eigenvector is most
    parallel to the gradient of the energy on the apex section (exactly 1 for a conservative
    map, since ``grad E . DP = grad E``); ``energy_alignment`` is that cosine. ``stable`` is
    True when every other eigenvalue lies strictly inside the unit circle.
    """

    values: np.ndarray
    errors: np.ndarray
    energy_index: int
    energy_alignment: float

    @property
    def stable(self) -> bool:
        others = np.delete(np.abs(self.values), self.energy_index)
        return bool(np.all(others < 1.0))


def energy_gradient(dyn: Dynamics, apex: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Gradient of the total energy with respect to the apex section state (J per unit)."""
    grad, _ = central_jacobian(lambda x: np.array([apex_energy(dyn, x)]), np.asarray(apex, float), h)
    return grad[0]


def eigen_analysis(dp: np.ndarray, dp_check: np.ndarray, grad_energy: np.ndarray) -> Eigenvalues:
    """Eigenvalues of ``dp`` (sorted by magnitude), errors against ``dp_check``, energy one."""
    values, left = scipy.linalg.eig(dp, left=True, right=False)
    order = np.argsort(-np.abs(values), kind="stable")
    values, left = values[order], left[:, order]
    check = np.linalg.eigvals(dp_check)
    errors = np.array([np.min(np.abs(check - v)) for v in values])
    g = grad_energy / np.linalg.norm(grad_energy)
    align = np.abs(left.conj().T @ g) / np.linalg.norm(left, axis=0)
    k = int(np.argmax(align))
    return Eigenvalues(values, errors, k, float(align[k]))


@dataclass(frozen=True)
class CycleMeasures:
    """Measures of one cycle simulated from the fixed point (units: s, rad, m, N, J)."""

    period: float
    stance_time: float
    flight_time: float
    touchdown_leg_angle: float
    liftoff_leg_angle: float
    min_leg_length: float
    min_grf_z: float
    negative_grf_time: float
    energy_change: float
    impact_loss: float
    liftoff_loss: float
    speed_mismatch: float
    """``xdot`` after one cycle minus ``xdot`` at the fixed point (m/s): 0 for a periodic gait."""
    touchdown_slip: float = float("nan")
    """The foot's velocity across the hip-foot line just before touchdown, ``d x v`` with ``d``
    the unit vector from hip to foot (m/s, counter-clockwise about ``-y`` positive): the part
    of the foot's motion the impact stops on a massless leg, whose square the impact loses."""
    liftoff_stretch: float = float("nan")
    """The hip-foot distance at liftoff minus its value with every joint at rest (m; ``l - l0``
    for the paper's models): what the liftoff reset of a massless leg takes back, whose square
    (times the spring's stiffness) the liftoff loses. Its root along a branch is the
    energy-neutral cycle."""
    touchdown_zdot: float = float("nan")
    """The base's vertical velocity at touchdown (m/s; < 0: touchdown while descending)."""
    liftoff_zdot: float = float("nan")
    """The base's vertical velocity at liftoff (m/s; > 0: the lowest point was in stance)."""


def cycle_measures(dyn: Dynamics, sim: Simulation, steps: int = 1) -> CycleMeasures:
    """Measures of the first ``steps`` steps of a recorded simulation (``record=True``): one
    cycle of a period-``steps`` orbit. Times and losses are summed over the steps, the extremes
    taken over them, the angles are those of the first step, and the energy change and speed
    mismatch compare the apex ``steps`` steps later with the first."""
    first, part = sim.steps[0], sim.steps[:steps]
    last = part[-1]
    k = dyn.layout.index("xdot")
    e0 = apex_energy(dyn, first.apex_before)
    e1 = last.apex.energy_after
    return CycleMeasures(
        period=sum(s.period for s in part),
        stance_time=sum(s.stance_time for s in part),
        flight_time=sum(s.flight_time for s in part),
        touchdown_leg_angle=leg_angle(dyn, first.touchdown.before),
        liftoff_leg_angle=leg_angle(dyn, first.liftoff.before),
        min_leg_length=min(s.min_leg_length for s in part),
        min_grf_z=float(min(s.min_grf_z for s in part)),
        negative_grf_time=float(sum(s.negative_grf_time for s in part)),
        energy_change=float(e1 - e0),
        impact_loss=sum(s.impact_loss for s in part),
        liftoff_loss=sum(s.liftoff_loss for s in part),
        speed_mismatch=float(last.apex_after[k] - first.apex_before[k]),
        touchdown_slip=touchdown_slip(dyn, first.touchdown.before),
        liftoff_stretch=leg_length(dyn, first.liftoff.before) - dyn.hopper.rest_leg_length,
        touchdown_zdot=float(first.touchdown.before[dyn.layout.nq + 1]),
        liftoff_zdot=float(first.liftoff.before[dyn.layout.nq + 1]),
    )


def leg_length(dyn: Dynamics, y: np.ndarray) -> float:
    """The hip-foot distance at state ``y`` (m)."""
    hip, foot = dyn.hip_and_foot(y[: dyn.layout.nq])
    return float(np.linalg.norm(foot - hip))


def touchdown_slip(dyn: Dynamics, y: np.ndarray) -> float:
    """The foot's velocity across the hip-foot line at state ``y`` (m/s; CycleMeasures)."""
    q, v = y[: dyn.layout.nq], y[dyn.layout.nq :]
    hip, foot = dyn.hip_and_foot(q)
    d = (foot - hip) / np.linalg.norm(foot - hip)
    vel = dyn.contact_jacobian(q) @ v
    return float(d[0] * vel[1] - d[1] * vel[0])


def leg_angle(dyn: Dynamics, y: np.ndarray) -> float:
    """Angle of the hip-to-foot line from the downward vertical, counter-clockwise (rad): the
    foot ahead of the hip is positive; ``theta + phi`` for the paper's models."""
    hip, foot = dyn.hip_and_foot(y[: dyn.layout.nq])
    return float(np.arctan2(foot[0] - hip[0], hip[1] - foot[1]))


def apex_energy(dyn: Dynamics, apex: np.ndarray) -> float:
    """Total energy (J) of the full state at the apex section state ``apex``."""
    return state_energy(dyn, dyn.layout.full(apex))

"""The trajectory of a recorded simulation: samples of the states, phases, ground reaction
forces and energies, and each phase's dense output for resampling. Times in s, forces in N,
energies in J."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from hopper_pin.dynamics.terms import state_energy
from hopper_pin.hybrid.phases import PhaseDynamics

FLIGHT, STANCE = 0, 1
"""Phase codes of :attr:`Trajectory.phase`."""
MINIMUM_XATOL = 1e-12
"""Time tolerance (s) of a located minimum of ``f_z``."""


@dataclass
class Trajectory:
    """Samples of the hybrid trajectory; states at events appear twice (before and after).

    ``t`` (N,), ``y`` (N, 2n) full states, ``phase`` (N,) 0 flight / 1 stance, ``grf`` (N, 2)
    ground reaction force (zero in flight), ``energy`` (N,) total energy. ``segments`` keeps each
    phase's dense output ``(phase, t0, t1, OdeSolution)`` for resampling.
    """

    t: np.ndarray
    y: np.ndarray
    phase: np.ndarray
    grf: np.ndarray
    energy: np.ndarray
    segments: list[tuple[int, float, float, object]] = field(repr=False)

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States (len(times), 2n) and phases at ``times`` from the dense output."""
        times = np.asarray(times, dtype=float)
        ys = np.empty((len(times), self.y.shape[1]))
        phases = np.empty(len(times), dtype=int)
        for i, t in enumerate(times):
            for phase, t0, t1, sol in self.segments:
                if t <= t1 or (phase, t0, t1, sol) == self.segments[-1]:
                    ys[i] = sol(min(max(t, t0), t1))
                    phases[i] = phase
                    break
        return ys, phases


class Recorder:
    """Collects the trajectory of a recorded simulation."""

    SAMPLES_PER_STEP = 8

    def __init__(self, flows: PhaseDynamics | None, terms=None) -> None:
        self.flows = flows
        """The flows of the current step (a controller may change them at an apex)."""
        self.terms = terms
        """``terms(y (N, 2n), phase (N,)) -> (grf (N, 2), energy (N,))`` for many samples at once
        (the compiled core's), instead of the flows one sample at a time."""
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.phase: list[int] = []
        self.owner: list[PhaseDynamics] = []
        self.segments: list[tuple[int, float, float, object]] = []

    def add(self, phase: int, sol) -> None:
        """The phase solved as ``sol`` (``phase_solver.PhaseSolution``, with its dense output)."""
        ts = sol.t
        if sol.sol is not None and len(ts) > 1:
            fine = np.linspace(0.0, 1.0, self.SAMPLES_PER_STEP, endpoint=False)
            t_last = ts[-1]  # the terminal event's time, where solve_ivp stops
            ts = np.concatenate([a + (b - a) * fine for a, b in zip(ts[:-1], ts[1:])])
            ts = np.append(ts, t_last)
            ys = sol.sol(ts).T
            self.segments.append((phase, float(sol.t[0]), float(t_last), sol.sol))
        else:
            ys = sol.y.T
        self.t.extend(ts)
        self.y.extend(ys)
        self.phase.extend([phase] * len(ts))
        self.owner.extend([self.flows] * len(ts))

    def jump(self, t: float, y: np.ndarray, phase: int) -> None:
        self.t.append(t)
        self.y.append(y.copy())
        self.phase.append(phase)
        self.owner.append(self.flows)

    @staticmethod
    def _grf(flows: PhaseDynamics, y: np.ndarray, phase: int) -> np.ndarray:
        return flows.stance(np.ascontiguousarray(y))[1] if phase == STANCE else np.zeros(2)

    def stance_stats(self, t0: float, t1: float) -> tuple[float, float]:
        """The least ``f_z`` (N) of the stance from ``t0`` to ``t1`` and the time (s) with
        ``f_z < 0``.

        The least is taken at the stance's start (just after the impact and a controller's change
        there) and at each local minimum
        inside it, located on the dense output by Brent's method between the samples around a
        least sample; not at liftoff, where the guard ends the stance at ``f_z = 0`` (the force's
        last fall to 0 is the liftoff itself). The time below 0 interpolates the samples linearly.
        """
        ts = np.array(self.t)
        idx = [i for i in range(len(ts)) if self.phase[i] == STANCE and t0 <= ts[i] < t1]
        # of samples at one instant (an event's, before and after a controller's change) the last
        idx = [i for i, j in zip(idx, [*idx[1:], None]) if j is None or ts[j] > ts[i]]
        fz = np.append(self._forces(idx), 0.0)
        tt = np.append(ts[idx], t1)
        low = fz[0]
        for j in range(1, len(idx)):
            if fz[j] < fz[j - 1] and fz[j] <= fz[j + 1]:
                low = min(low, fz[j])
                sol = self._segment(idx[j - 1 : j + 2], tt[j - 1], tt[j + 1])
                if sol is not None:
                    flows = self.owner[idx[j]]
                    found = minimize_scalar(
                        lambda t, sol=sol, flows=flows: self._force(flows, sol(t)), bounds=(tt[j - 1], tt[j + 1]),
                        method="bounded", options={"xatol": MINIMUM_XATOL},
                    )  # fmt: skip
                    low = min(low, float(found.fun))
        a, b, dt = fz[:-1], fz[1:], np.diff(tt)
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(
                (a < 0) & (b < 0),
                1.0,
                np.where(a < 0, a / (a - b), np.where(b < 0, b / (b - a), 0.0)),
            )
        return float(low), float(np.sum(dt * frac))

    def _forces(self, idx: list[int]) -> np.ndarray:
        """``f_z`` (N) at the samples ``idx`` (all in stance)."""
        if self.terms is not None and idx:
            return self.terms(np.array([self.y[i] for i in idx]), np.full(len(idx), STANCE))[0][:, 1]
        return np.array([self._force(self.owner[i], self.y[i]) for i in idx])

    def _segment(self, samples: list[int], t0: float, t1: float):
        """The dense output of the one stance segment that holds ``[t0, t1]``, where the samples
        there share one model (no controller's change between them); else None."""
        if len({id(self.owner[i]) for i in samples}) > 1:
            return None
        for phase, a, b, sol in self.segments:
            if phase == STANCE and a <= t0 and t1 <= b:
                return sol
        return None

    def _force(self, flows, y) -> float:
        """``f_z`` (N) at the stance state ``y`` under ``flows`` (or the core's terms)."""
        y = np.asarray(y, dtype=float)
        if self.terms is not None:
            return float(self.terms(y[None, :], np.full(1, STANCE))[0][0, 1])
        return float(self._grf(flows, y, STANCE)[1])

    def finish(self) -> Trajectory:
        y = np.array(self.y).reshape(len(self.y), -1)
        phase = np.array(self.phase, dtype=int)
        owners = self.owner
        if self.terms is not None and len(y):
            grf, e = self.terms(y, phase)
            return Trajectory(np.array(self.t), y, phase, np.array(grf), np.array(e), self.segments)
        grf = (
            np.array([self._grf(f, yi, p) for f, yi, p in zip(owners, y, phase)])
            if len(y)
            else np.zeros((0, 2))
        )
        e = np.array([state_energy(f.dyn, yi) for f, yi in zip(owners, y)])
        return Trajectory(np.array(self.t), y, phase, grf, e, self.segments)

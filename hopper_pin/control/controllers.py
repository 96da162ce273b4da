"""The laws as controllers for ``hybrid.simulate``: ``u_k = clip(u* - K (x_k - x*))`` at each
apex, the predictive law's simulated steps, and LQR's updates within the step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from hopper_pin.control.cycle import StepLinearization, state_entries, step_map
from hopper_pin.control.inputs import AT_BOTTOM, AT_TOUCHDOWN, StepInputs
from hopper_pin.control.laws import Law, Predictive, Update, WithinStepLQR
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.model.hopper import Hopper

RUN_RTOL, RUN_ATOL = 1e-11, 1e-13
"""Integration tolerances of closed-loop runs and of the predictive law's predictions: tight
enough that each hop's energy balance closes (``ClosedLoopRun.energy_residual``) to far below
1e-8 J on the paper's models."""


@dataclass
class StepFeedback:
    """``u_k = clip(u* - K (x_k - x*))`` computed at each apex; its touchdown and bottom parts are
    applied at that step's touchdown and bottom. ``history`` keeps each step's inputs."""

    inputs: StepInputs
    x: np.ndarray
    u: np.ndarray
    K: np.ndarray
    history: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.at_bottom = self._at_bottom if self.inputs.at_bottom else None

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        return self._chosen(self.inputs.clip(self.u - self.K @ (np.asarray(apex, dtype=float) - self.x)))

    def _chosen(self, u: np.ndarray) -> dict[str, float]:
        """Keep the step's inputs ``u``; their part set at apex."""
        self.history.append(u)
        apex, self._touchdown, self._bottom = self.inputs.split(u)
        return apex

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self._touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self._bottom


@dataclass
class PredictiveFeedback(StepFeedback):
    """:class:`Predictive`'s law as a controller, predicting each step with ``step(x, u)`` (the
    apex one step later, None for a fall) and the cycle's ``B``; ``predicted`` counts the
    simulated steps. The chord steps stop when no input moves by ``tol`` (each in its own unit)."""

    step: Callable[[np.ndarray, np.ndarray], np.ndarray | None] | None = None
    B: np.ndarray | None = None
    S: np.ndarray | None = None
    R: np.ndarray | None = None
    max_iter: int = 8
    tol: float = 1e-6
    predicted: int = 0

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        x = np.asarray(apex, dtype=float)
        BS = self.B.T @ self.S
        H = BS @ self.B + self.R
        u = self.inputs.clip(self.u - self.K @ (x - self.x))
        good = None
        for _ in range(self.max_iter):
            p = self.step(x, u)
            self.predicted += 1
            if p is None:
                u = (u + (self.u if good is None else good)) / 2
                continue
            good = u
            du = self._bounded_step(H, BS @ (p - self.x) + self.R @ (u - self.u), u)
            u = self.inputs.clip(u + du)
            if np.abs(du).max() < self.tol:
                break
        else:
            u = u if good is None else good
        return self._chosen(u)

    def _bounded_step(self, H: np.ndarray, g: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``argmin 1/2 du^T H du + g^T du`` with ``u + du`` within the bounds (bounded-variable
        least squares on the Cholesky factor of ``H``)."""
        low, high = np.array(self.inputs.bounds).T
        if np.all(np.isinf(low)) and np.all(np.isinf(high)):
            return -np.linalg.solve(H, g)
        L = np.linalg.cholesky(H)
        rhs = -scipy.linalg.solve_triangular(L, g, lower=True)
        return scipy.optimize.lsq_linear(L.T, rhs, bounds=(low - u, high - u), method="bvls").x


@dataclass
class WithinStepFeedback(StepFeedback):
    """:class:`StepFeedback` whose inputs still to come are solved for again at each event of
    ``updates`` (:class:`WithinStepLQR`); ``history`` keeps the inputs applied."""

    updates: tuple[Update, ...] = ()
    keep: list[int] = field(default_factory=list)
    """The state's entries the updates read (all but the base ``x``)."""

    def _update(self, timing: str, y: np.ndarray) -> None:
        for up in self.updates:
            if up.timing == timing:
                u = self.history[-1].copy()
                rest, done = list(up.rest), list(up.set)
                dy = np.asarray(y, dtype=float)[self.keep] - up.y
                u[rest] = self.u[rest] - up.K_y @ dy - up.K_set @ (u[done] - self.u[done])
                self.history[-1] = self.inputs.clip(u)
                _, self._touchdown, self._bottom = self.inputs.split(self.history[-1])

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        self._update(AT_TOUCHDOWN, y)
        return self._touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        self._update(AT_BOTTOM, y)
        return self._bottom


def feedback(hopper: Hopper, lin: StepLinearization, K: Law, dyn=None) -> StepFeedback:
    """The controller of the gain ``K`` (``u = u* - K (x - x*)``), of LQR with updates within the
    step, or of the predictive law, whose predictions simulate ``dyn`` (default the backend's
    dynamics) at the runs' tolerances."""
    cycle, inputs = lin.cycle, lin.inputs
    if isinstance(K, WithinStepLQR):
        return WithinStepFeedback(
            inputs, cycle.x, cycle.u, K.K, updates=K.updates, keep=state_entries(hopper)
        )
    if not isinstance(K, Predictive):
        return StepFeedback(inputs, cycle.x, cycle.u, K)
    dyn = dynamics_class()(hopper) if dyn is None else dyn

    def step(x: np.ndarray, u: np.ndarray) -> np.ndarray | None:
        return step_map(hopper, inputs, x, u, RUN_RTOL, RUN_ATOL, dyn)

    return PredictiveFeedback(inputs, cycle.x, cycle.u, K.K, step=step, B=lin.B, S=K.S, R=K.R,
                              max_iter=K.max_iter, tol=K.tol)  # fmt: skip

"""Step-to-step feedback on the apex map: linearization, controllability and LQR.

At a fixed point ``x*`` with inputs ``u*`` (registry parameters set once per step at apex, e.g.
``hip.rest`` and ``leg.rest``), the apex map is linearized as
``x_{k+1} - x* = A (x_k - x*) + B (u_k - u*)`` with ``A = dP/dx`` and ``B = dP/du`` exact from
the variational equations (``ApexMap(method="variational")``). A gain ``K`` closes the loop with
``u_k = u* - K (x_k - x*)``; its linear closed-loop multipliers are the eigenvalues of
``A - B K``. :class:`~hopper_pin.control.controllers.StepFeedback` is that law as a controller
for ``hybrid.simulate``.

Inputs held over a whole step (a rest angle or length) do no work to first order: the energy
mode (multiplier ~1) is not controllable with them (``controllability`` says so); holding the
speed against the losses needs an input that changes the energy within a step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hopper_pin.errors import InputError
from hopper_pin.maps.poincare import ApexMap
from hopper_pin.model.hopper import Hopper


@dataclass(frozen=True)
class LinearizedGait:
    """``A`` (section size squared) and ``B`` (section size x inputs) at ``x`` with ``u``."""

    x: np.ndarray
    inputs: tuple[str, ...]
    u: np.ndarray
    A: np.ndarray
    B: np.ndarray


def linearize(hopper: Hopper, x: np.ndarray, inputs: Sequence[str]) -> LinearizedGait:
    """The exact linearization of the apex map at the section state ``x`` in the ``inputs``."""
    inputs = tuple(inputs)
    if not inputs:
        raise InputError("inputs: expected at least one registry parameter")
    mono = ApexMap(hopper, method="variational").jacobian(x, wrt=inputs)
    if not mono.success:
        raise InputError(f"cannot linearize here: {mono.message}")
    u = np.array([float(hopper.value(p)) for p in inputs])
    return LinearizedGait(np.asarray(x, dtype=float), inputs, u, mono.matrix, mono.parameter_jacobian)


@dataclass(frozen=True)
class Controllability:
    """The Hautus (PBH) test per mode: ``rank [A - mu I, B] = n`` for each multiplier ``mu`` of
    ``A``, judged by the smallest singular value relative to the largest (``margins``)."""

    multipliers: np.ndarray
    margins: np.ndarray
    tol: float

    @property
    def unreachable(self) -> np.ndarray:
        """Multipliers whose modes the inputs cannot move (to first order)."""
        return self.multipliers[self.margins < self.tol]

    @property
    def controllable(self) -> bool:
        return not len(self.unreachable)

    @property
    def stabilizable(self) -> bool:
        """Every unreachable mode is inside the unit circle (LQR then exists)."""
        return bool(np.all(np.abs(self.unreachable) < 1.0))

    @property
    def message(self) -> str:
        if self.controllable:
            return "controllable"
        listed = ", ".join(f"{v:.6g}" for v in self.unreachable)
        verdict = "stabilizable" if self.stabilizable else "not stabilizable"
        return f"not controllable ({verdict}): the inputs cannot move the modes with multipliers {listed}"


def controllability(A: np.ndarray, B: np.ndarray, tol: float = 1e-5) -> Controllability:
    """The Hautus test of ``(A, B)`` for every multiplier of ``A``; a mode is unreachable where the
    smallest singular value relative to the largest is below ``tol``."""
    n = A.shape[0]
    mu = np.linalg.eigvals(A)
    margins = []
    for v in mu:
        s = np.linalg.svd(np.hstack((A - v * np.eye(n), B)), compute_uv=False)
        margins.append(s[-1] / s[0])
    return Controllability(mu, np.array(margins), tol)


def dlqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The discrete LQR gain ``K = (R + B^T P B)^-1 B^T P A`` and ``P`` from
    ``scipy.linalg.solve_discrete_are`` (cost ``sum x^T Q x + u^T R u``)."""
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


def closed_loop_multipliers(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``A - B K``, largest magnitude first."""
    values = np.linalg.eigvals(A - B @ K)
    return values[np.argsort(-np.abs(values), kind="stable")]

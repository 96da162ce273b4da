"""Newton's method on a return map's fixed-point equations: the one iteration of the package.

Every caller solves ``F(u) = 0`` for ``F`` some ``P(x) - x``, where ``F`` is None when the hopper
falls before the next apex: the gait search (:func:`~hopper_pin.gaits.solver.newton`, also the
corrector of ``newton_free_parameter``), the atlas's correction at a grid value and the
controlled cycle. They differ only in what is passed here: the residual, the Jacobian's source
(central differences or the variational equations), how the linear system is solved
(:func:`solve_step` or :func:`least_squares_step`) and the step rule (:class:`Backtracking`
or :class:`FullStep`). Every iteration stops at ``max|F| < tol``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from hopper_pin.hybrid.events import Name
from hopper_pin.maps.poincare import central_jacobian

Residual = Callable[[np.ndarray], np.ndarray | None]
"""``F(u)``, or None where the hopper falls."""
Jacobian = Callable[[np.ndarray], tuple[np.ndarray | None, int]]
"""``dF/du`` at ``u`` (None where a point it needs falls) and the return maps it took."""
Solve = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""The Newton step ``du`` from the Jacobian ``J`` and the residual ``r``: ``J du = -r``."""


class NewtonStatus(Name):
    """How Newton's method ended."""

    CONVERGED = "converged"
    MAX_ITER = "max_iter"
    """The iteration limit was reached."""
    FALLS = "falls"
    """The start, a point of the Jacobian or (full steps) an iterate falls before the next apex."""
    LINE_SEARCH = "line_search"
    """No step length down to ``rho / 2^max_halvings`` lowered the residual."""
    SINGULAR = "singular"
    """The Jacobian ``D(P(x) - x)`` is singular."""
    NO_ROOT = "no_root"
    """Free parameter: the put-back equation has an extremum short of zero (no such cycle)."""


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of Newton's method. ``residuals`` holds ``max|P(x) - x|`` per iterate."""

    u: np.ndarray
    success: bool
    status: NewtonStatus
    message: str
    nit: int
    nfev: int
    residuals: tuple[float, ...]
    steps: tuple[float, ...]
    """The relaxation ``rho`` actually taken at each iteration."""
    jacobian: np.ndarray | None = None
    """The last Jacobian ``d(P(x) - x)/du`` of the equations Newton solved with (None if none)."""


@dataclass(frozen=True)
class Trial:
    """What a step rule made of a Newton step: the new iterate ``u``, its residual ``r`` and the
    fraction ``step`` of the Newton step taken; or, with ``u`` None, the status and message that
    end the iteration."""

    u: np.ndarray | None
    r: np.ndarray | None = None
    step: float = 0.0
    status: NewtonStatus | None = None
    message: str = ""


@dataclass(frozen=True)
class Backtracking:
    """Damped steps: ``u + rho du``, halved up to ``max_halvings`` times while the trial point
    falls or does not lower ``max|F|``."""

    rho: float = 1.0
    max_halvings: int = 12

    def __call__(self, residual: Residual, u: np.ndarray, du: np.ndarray, norm: float) -> Trial:
        """The first trial point along ``du`` from ``u`` whose residual is below ``norm``."""
        step = self.rho
        for _ in range(self.max_halvings + 1):
            trial = u + step * du
            r = residual(trial)
            if r is not None and np.abs(r).max() < norm:
                return Trial(trial, r, step)
            step *= 0.5
        message = f"no step down to rho = {step * 2:.1e} lowered the residual {norm:.2e}"
        return Trial(None, status=NewtonStatus.LINE_SEARCH, message=message)


@dataclass(frozen=True)
class FullStep:
    """The whole Newton step ``u + du``, taken whatever the residual there; an iterate that falls
    ends the iteration."""

    def __call__(self, residual: Residual, u: np.ndarray, du: np.ndarray, norm: float) -> Trial:
        """``u + du`` and its residual."""
        trial = u + du
        r = residual(trial)
        if r is None:
            return Trial(
                None, status=NewtonStatus.FALLS, message="a Newton iterate falls before the next apex"
            )
        return Trial(trial, r, 1.0)


StepRule = Callable[[Residual, np.ndarray, np.ndarray, float], Trial]
"""``rule(residual, u, du, max|F(u)|)``: :class:`Backtracking`, :class:`FullStep`."""


def solve_step(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The Newton step of a square system, ``J^-1 (-r)`` (LinAlgError where ``J`` is singular)."""
    return np.linalg.solve(J, -r)


def least_squares_step(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The minimum-norm least-squares Newton step, ``-J^+ r``."""
    return -np.linalg.lstsq(J, r, rcond=None)[0]


def counted_central_jacobian(
    residual: Residual, u: np.ndarray, steps: float | Sequence[float]
) -> tuple[np.ndarray | None, int]:
    """Central differences of ``residual`` at ``u`` with ``steps`` (one per unknown, or one for
    all; :func:`~hopper_pin.maps.poincare.central_jacobian`) and the residual evaluations taken."""
    count = 0

    def counted(w: np.ndarray) -> np.ndarray | None:
        nonlocal count
        count += 1
        return residual(w)

    D, _ = central_jacobian(counted, u, steps)
    return D, count


def converged_message(norms: Sequence[float], tol: float, it: int) -> str:
    """The message of a converged iteration (``norms``: ``max|F|`` per iterate)."""
    return f"residual {norms[-1]:.2e} < tol {tol:.0e} after {it} iteration(s)"


def max_iter_message(norms: Sequence[float], tol: float, max_iter: int) -> str:
    """The message of an iteration stopped at its limit (``norms``: ``max|F|`` per iterate)."""
    return f"residual {norms[-1]:.2e} >= tol {tol:.0e} after {max_iter} iterations"


def iterate(
    residual: Residual,
    jacobian: Jacobian,
    u0: np.ndarray,
    *,
    tol: float,
    max_iter: int,
    solve: Solve = solve_step,
    rule: StepRule = FullStep(),
) -> NewtonResult:
    """Newton's method for ``F(u) = 0`` from ``u0``.

    Parameters
    ----------
    residual : callable
        ``F(u)`` (in the units of the equations: m, rad, m/s, rad/s for a section state), or
        None where the hopper falls.
    jacobian : callable
        ``u -> (dF/du or None, return maps taken)``: None where a point it needs falls.
    u0 : numpy.ndarray
        The start, in the units of the unknowns.
    tol : float
        Converged when ``max|F(u)| < tol``, in the units of ``F``.
    max_iter : int
        Newton steps allowed.
    solve : callable
        The Newton step from ``(J, F)``: :func:`solve_step` (default) or :func:`least_squares_step`.
    rule : callable
        How much of the step is taken: :class:`FullStep` (default) or :class:`Backtracking`.

    Returns
    -------
    NewtonResult
        The last iterate, the status (converged, max_iter, falls, singular or line_search), the
        steps taken, ``max|F|`` per iterate, the evaluations of ``F`` (those of the Jacobian
        included) and the last Jacobian.
    """
    nfev = 0

    def F(u: np.ndarray) -> np.ndarray | None:
        nonlocal nfev
        nfev += 1
        return residual(u)

    u = np.asarray(u0, dtype=float).copy()
    r = F(u)
    norms: list[float] = []
    taken: list[float] = []
    D = None

    def result(status: NewtonStatus, message: str, it: int) -> NewtonResult:
        ok = status is NewtonStatus.CONVERGED
        return NewtonResult(u, ok, status, message, it, nfev, tuple(norms), tuple(taken), D)

    if r is None:
        return result(NewtonStatus.FALLS, "the initial guess falls before the next apex", 0)
    norms.append(float(np.abs(r).max()))
    for it in range(max_iter + 1):
        if norms[-1] < tol:
            return result(NewtonStatus.CONVERGED, converged_message(norms, tol, it), it)
        if it == max_iter:
            break
        D, count = jacobian(u)
        nfev += count
        if D is None:
            msg = "a finite-difference point falls (eps too large or at the edge of the basin)"
            return result(NewtonStatus.FALLS, msg, it)
        try:
            du = solve(D, r)
        except np.linalg.LinAlgError:
            return result(NewtonStatus.SINGULAR, "I - DP is singular", it)
        trial = rule(F, u, du, norms[-1])
        if trial.u is None:
            return result(trial.status, trial.message, it)
        u, r = trial.u, trial.r
        norms.append(float(np.abs(r).max()))
        taken.append(trial.step)
    return result(NewtonStatus.MAX_ITER, max_iter_message(norms, tol, max_iter), max_iter)

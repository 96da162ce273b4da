"""``find_gait``: from a model to a passive limit cycle, its stability and its report."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ._version import __version__
from .analysis import (
    CycleMeasures,
    Eigenvalues,
    cycle_measures,
    eigen_analysis,
    energy_gradient,
    values_for_json,
)
from .guesses import ScanGrid, scan
from .hybrid import DEFAULT_ATOL, DEFAULT_RTOL, simulate
from .model import Hopper
from .search import (
    DEFAULT_EPS,
    DEFAULT_FD_ATOL,
    DEFAULT_FD_RTOL,
    GaitProblem,
    NewtonResult,
    monodromy,
    newton,
    newton_free_parameter,
)

SURVIVAL_CAP = 50


@dataclass(frozen=True)
class FixedPoint:
    """A converged fixed point with its analysis."""

    apex: np.ndarray
    """Apex section state, in the order of ``names`` (``[z, theta, phi, xdot, thetadot, phidot]``)."""
    parameters: dict
    """Free parameters at the fixed point, by name."""
    newton: NewtonResult
    monodromy: np.ndarray
    eigen: Eigenvalues
    measures: CycleMeasures
    steps_survived: int
    """Steps a forward simulation from the fixed point completes (at most SURVIVAL_CAP)."""
    fall_reason: str | None
    residual_check: float
    """``max|P(x*) - x*|`` on the equations, re-evaluated after the search."""
    full_state: np.ndarray
    """Full state (2n,) at apex, Table II layout ``[x, z, theta, phi, l, xdot, zdot, thetadot, phidot, ldot]``."""
    names: tuple[str, ...] = ()
    """Section coordinate names."""
    state_names: tuple[str, ...] = ()
    """Full state names."""


@dataclass(frozen=True)
class GaitResult:
    """Outcome of :func:`find_gait`, like scipy's OptimizeResult: a failure is a status."""

    success: bool
    status: str
    message: str
    model: str
    source: str
    parameters: dict
    settings: dict
    fixed_points: list[FixedPoint]
    tried: list[dict] = field(default_factory=list)
    """Each start tried: origin ('guess', 'stored', 'scan'), state, Newton status and message."""
    robot: dict = field(default_factory=dict)
    """The robot description (:meth:`HopperSpec.to_json`): plain URDF, its sha256, overrides."""
    units: dict = field(default_factory=dict)
    """Unit of each entry of ``parameters``."""

    @property
    def best(self) -> FixedPoint | None:
        return self.fixed_points[0] if self.fixed_points else None

    def to_json(self) -> dict:
        return {
            "version": __version__,
            "model": self.model,
            "source": self.source,
            "robot": self.robot,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "parameters": self.parameters,
            "units": self.units,
            "settings": self.settings,
            "fixed_points": [_fixed_point_json(fp) for fp in self.fixed_points],
            "tried": self.tried,
        }


def _fixed_point_json(fp: FixedPoint) -> dict:
    m = asdict(fp.measures)
    return {
        "apex": dict(zip(fp.names, map(float, fp.apex))),
        "full_state": dict(zip(fp.state_names, map(float, fp.full_state))),
        "free_parameters": fp.parameters,
        "eigenvalues": values_for_json(fp.eigen.values),
        "eigenvalue_errors": [float(e) for e in fp.eigen.errors],
        "energy_eigenvalue_index": fp.eigen.energy_index,
        "energy_eigenvector_alignment": fp.eigen.energy_alignment,
        "stable": fp.eigen.stable,
        "monodromy": fp.monodromy.tolist(),
        "newton": {
            "status": fp.newton.status,
            "message": fp.newton.message,
            "nit": fp.newton.nit,
            "nfev": fp.newton.nfev,
            "residuals": list(fp.newton.residuals),
            "rho": list(fp.newton.steps),
        },
        "residual_check": fp.residual_check,
        "cycle": m,
        "grf_negative": m["min_grf_z"] < 0,
        "steps_survived": fp.steps_survived,
        "survival_cap": SURVIVAL_CAP,
        "fall_reason": fp.fall_reason,
    }


def find_gait(
    hopper: Hopper,
    speed: float = 5.0,
    *,
    guess: np.ndarray | None = None,
    free: tuple[str, ...] = (),
    fix: dict[str, float] | None = None,
    rho: float = 1.0,
    tol: float = 1e-10,
    max_iter: int = 30,
    eps: float = DEFAULT_EPS,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    fd_rtol: float = DEFAULT_FD_RTOL,
    fd_atol: float = DEFAULT_FD_ATOL,
    scan_grid: ScanGrid | None = None,
    scan_candidates: int = 6,
    workers: int | None = None,
    progress: bool = True,
) -> GaitResult:
    """Find a passive limit cycle at forward speed ``speed`` (m/s) and analyse it.

    Starts: ``guess`` if given; else the model's stored guess (with ``xdot`` set to ``speed``);
    if that does not converge, the best ``scan_candidates`` points of a scan of symmetric apex
    states. ``free`` lists parameters added to the unknowns (each puts the ``xdot`` equation
    back). ``fix`` holds apex coordinates fixed besides ``xdot`` (name -> value); the starts are
    set to those values. Distinct fixed points are all reported, best residual first.
    """
    if not np.isfinite(speed):
        raise ValueError(f"speed must be finite, got {speed}")
    fixed = {"xdot": float(speed), **{k: float(v) for k, v in (fix or {}).items() if k != "xdot"}}
    problem = GaitProblem(hopper, tuple(fixed.items()), tuple(free), rtol, atol, fd_rtol, fd_atol)
    settings = {
        "speed": speed,
        "fixed": fixed,
        "free": list(free),
        "rho": rho,
        "tol": tol,
        "max_iter": max_iter,
        "eps": eps,
        "rtol": rtol,
        "atol": atol,
        "fd_rtol": fd_rtol,
        "fd_atol": fd_atol,
    }
    starts: list[tuple[str, np.ndarray]] = []
    if guess is not None:
        starts.append(("guess", _with_fixed(hopper, guess, fixed)))
    elif hopper.guess is not None:
        starts.append(("stored", _with_fixed(hopper, hopper.guess, fixed)))
    tried: list[dict] = []
    found: list[FixedPoint] = []

    def attempt(origin: str, x0: np.ndarray) -> None:
        solve = newton_free_parameter if problem.free_parameters else newton
        res = solve(problem, problem.unknowns(x0), rho=rho, tol=tol, max_iter=max_iter, eps=eps)
        tried.append({"origin": origin, "start": x0.tolist(), "status": res.status, "message": res.message})
        if res.success and not any(np.abs(fp.newton.u - res.u).max() < 1e-6 for fp in found):
            found.append(_analyse(problem, res, eps))

    for origin, x0 in starts:
        attempt(origin, x0)
    if not found and guess is None:
        points, norms = scan(problem, scan_grid or ScanGrid(), workers, progress)
        for x0, n in zip(points[:scan_candidates], norms[:scan_candidates]):
            if np.isfinite(n):
                attempt("scan", x0)
    found.sort(key=lambda fp: fp.residual_check)
    params = dict(hopper.values)
    robot = hopper.spec.to_json()
    units = hopper.units
    if found:
        msg = f"found {len(found)} fixed point(s); best residual {found[0].residual_check:.1e}"
        return GaitResult(
            True, "found", msg, hopper.name, hopper.source, params, settings, found, tried, robot, units
        )
    msg = f"no fixed point from {len(tried)} start(s): " + "; ".join(
        f"{t['origin']}: {t['status']}" for t in tried
    )
    return GaitResult(
        False, "not_found", msg, hopper.name, hopper.source, params, settings, [], tried, robot, units
    )


def _with_fixed(hopper: Hopper, apex: np.ndarray, fixed: dict[str, float]) -> np.ndarray:
    x = np.array(apex, dtype=float)
    if x.shape != (hopper.layout.section_size,):
        names = ",".join(hopper.layout.section_names)
        raise ValueError(f"guess: expected {hopper.layout.section_size} numbers {names}, got shape {x.shape}")
    for name, value in fixed.items():
        x[hopper.layout.index(name)] = value
    return x


def _analyse(problem: GaitProblem, res: NewtonResult, eps: float) -> FixedPoint:
    apex = problem.apex(res.u)
    dyn = problem.dynamics(res.u)
    check = problem.residual(res.u)
    dp = monodromy(dyn, apex, eps, problem.fd_rtol, problem.fd_atol)
    dp_check = monodromy(dyn, apex, 10 * eps, problem.fd_rtol, problem.fd_atol)
    if dp is None or dp_check is None:
        raise RuntimeError("a finite-difference point of the monodromy matrix falls; use a smaller --eps")
    eig = eigen_analysis(dp, dp_check, energy_gradient(dyn, apex))
    one = simulate(dyn, apex, 1, rtol=problem.rtol, atol=problem.atol, record=True)
    survival = simulate(dyn, apex, SURVIVAL_CAP, rtol=problem.rtol, atol=problem.atol)
    n_free = len(problem.free_coordinates)
    return FixedPoint(
        apex=apex,
        parameters=dict(zip(problem.free_parameters, map(float, res.u[n_free:]))),
        newton=res,
        monodromy=dp,
        eigen=eig,
        measures=cycle_measures(dyn, one),
        steps_survived=len(survival.steps),
        fall_reason=None if survival.fall is None else survival.fall.reason,
        residual_check=float("inf") if check is None else float(np.abs(check).max()),
        full_state=dyn.layout.full(apex),
        names=dyn.layout.section_names,
        state_names=dyn.layout.names,
    )

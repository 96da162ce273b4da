"""``find_gait``: from a model to a passive limit cycle, its stability and its report.

Speeds in m/s, energies in J, lengths in m, forces in N, times in s.
"""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field, replace
from typing import Literal

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.engine.compiled import backend_name
from hopper_pin.errors import InputError
from hopper_pin.gaits.analysis import (
    CycleMeasures,
    Eigenvalues,
    apex_energy,
    cycle_measures,
    eigen_analysis,
    energy_gradient,
)
from hopper_pin.gaits.solver import GaitProblem, NewtonResult, newton, newton_free_parameter
from hopper_pin.gaits.starts import Progress, ScanGrid, scan
from hopper_pin.hybrid.events import FallReason
from hopper_pin.hybrid.simulation import simulate
from hopper_pin.maps.poincare import Monodromy
from hopper_pin.model.hopper import Hopper
from hopper_pin.settings import (
    ANALYSES,
    DEFAULT_MAX_SPEED_MISMATCH,
    DEFAULT_MONODROMY,
    DEFAULT_SPEED,
    MAX_SPEED,
    MONODROMY_METHODS,
    RTOL_MIN,
    SURVIVAL_CAP,
    NewtonOptions,
    Tolerances,
)

TIGHTER = 100.0
"""How many times tighter the integrator's tolerances are where a free parameter's reproducibility
is measured (:attr:`FixedPoint.parameter_change`)."""

Analysis = Literal["fixed_point", "stability", "full"]
"""How much :func:`find_gait` computes at each fixed point: the point only; with the monodromy
and its eigenvalues; with the cycle's measures and a forward simulation of SURVIVAL_CAP steps."""


@dataclass(frozen=True)
class FixedPoint:
    """A converged fixed point with as much analysis as was asked for (None where not computed)."""

    apex: np.ndarray
    """Apex section state, in the order of ``names`` (``[z, theta, phi, xdot, thetadot, phidot]``)."""
    parameters: dict
    """Free parameters at the fixed point, by name."""
    newton: NewtonResult
    residual_check: float
    """``max|P(x*) - x*|`` on the equations, re-evaluated after the search."""
    speed_mismatch: float
    """``xdot`` one cycle later minus ``xdot`` at the fixed point (m/s); 0 for a periodic gait."""
    energy_change: float
    """Total energy one apex later minus at the fixed point (J); 0 for a passive (lossless) gait."""
    passive: bool | None
    """A passive cycle: the whole state comes back, ``|speed_mismatch| <= max_speed_mismatch``
    (None when unknown, for results of version 0.2)."""
    full_state: np.ndarray
    """Full state (2n,) at apex, Table II layout ``[x, z, theta, phi, l, xdot, zdot, thetadot, phidot, ldot]``."""
    names: tuple[str, ...] = ()
    """Section coordinate names."""
    state_names: tuple[str, ...] = ()
    """Full state names."""
    monodromy: Monodromy | None = None
    """``DP`` with its error estimate ("stability" and "full"); its status says if a point fell."""
    eigen: Eigenvalues | None = None
    measures: CycleMeasures | None = None
    """Measures of one cycle ("full")."""
    steps_survived: int | None = None
    """Steps a forward simulation from the fixed point completes, at most SURVIVAL_CAP ("full")."""
    fall_reason: FallReason | None = None
    parameter_change: dict = field(default_factory=dict)
    """Each free parameter's relative change when the fixed point is solved again from it with the
    integrator's tolerances :data:`TIGHTER` times tighter (None where that solve fails): how far
    its digits are reproducible."""


@dataclass(frozen=True)
class GaitResult:
    """Outcome of :func:`find_gait`, like scipy's OptimizeResult: a failure is a status."""

    success: bool
    status: Literal["found", "not_passive", "not_found"]
    """``found``: at least one passive cycle; ``not_passive``: fixed points of the map, none of
    them periodic (the speed does not come back); ``not_found``: no fixed point."""
    message: str
    model: str
    source: str
    parameters: dict
    settings: dict
    fixed_points: list[FixedPoint]
    tried: list[dict] = field(default_factory=list)
    """Each start tried: origin ('guess', 'stored', 'scan'), start state, Newton status, message, nfev."""
    robot: dict = field(default_factory=dict)
    """The robot description (:meth:`HopperSpec.to_json`): plain URDF, its sha256, overrides."""
    units: dict = field(default_factory=dict)
    """Unit of each entry of ``parameters``."""
    version: str = ""
    """hopper-pin version that computed the result."""
    state_units: dict = field(default_factory=dict)
    """Unit of each full-state coordinate (``z``: m, ``thetadot``: rad/s, ...)."""

    @property
    def best(self) -> FixedPoint | None:
        """The first fixed point of the ranking (passive cycles first, then by speed mismatch)."""
        return self.fixed_points[0] if self.fixed_points else None

    @property
    def cycles(self) -> list[FixedPoint]:
        """The passive cycles among the fixed points."""
        return [fp for fp in self.fixed_points if fp.passive]

    @property
    def x(self) -> np.ndarray | None:
        """The best fixed point's apex section state (None when none was found)."""
        return None if self.best is None else self.best.apex

    @property
    def nit(self) -> int:
        """Newton iterations to the best fixed point (0 when none was found)."""
        return 0 if self.best is None else self.best.newton.nit

    @property
    def nfev(self) -> int:
        """Return-map evaluations of every Newton run (the scan's not counted)."""
        return int(sum(t.get("nfev", 0) for t in self.tried))

    @property
    def residuals(self) -> tuple[float, ...]:
        """``max|P(x) - x|`` per Newton iterate towards the best fixed point."""
        return () if self.best is None else self.best.newton.residuals

    @property
    def monodromy(self) -> np.ndarray | None:
        """The best fixed point's ``DP`` (None when not computed or not computable)."""
        mono = None if self.best is None else self.best.monodromy
        return None if mono is None else mono.matrix


def find_gait(
    hopper: Hopper,
    speed: float = DEFAULT_SPEED,
    *,
    guess: np.ndarray | None = None,
    free: tuple[str, ...] = (),
    fix: dict[str, float] | None = None,
    solver: NewtonOptions = NewtonOptions(),
    tolerances: Tolerances = Tolerances(),
    scan_grid: ScanGrid | None = None,
    scan_candidates: int = 6,
    analysis: Analysis = "full",
    max_speed_mismatch: float = DEFAULT_MAX_SPEED_MISMATCH,
    monodromy: str = DEFAULT_MONODROMY,
    executor: Executor | None = None,
    progress: Progress | None = None,
    backend: str | None = None,
) -> GaitResult:
    """Find a passive limit cycle at forward speed ``speed`` (m/s) and analyse it.

    Starts: ``guess`` if given; else the model's stored guess (with ``xdot`` set to ``speed``);
    if that does not converge, the best ``scan_candidates`` points of a scan of symmetric apex
    states (on ``executor`` if given, reporting to ``progress(done, total)``). ``free`` lists
    parameters added to the unknowns (each puts the ``xdot`` equation back). ``fix`` holds apex
    coordinates fixed besides ``xdot`` (name -> value); the starts are set to those values.
    ``solver`` holds Newton's options (its step, tolerance, iterations and difference step),
    ``tolerances`` the integrator's (:class:`~hopper_pin.settings.Tolerances`).
    ``analysis`` (see :data:`Analysis`) says how much to compute per fixed point; ``monodromy``
    how Newton's Jacobian and ``DP`` are computed (``"variational"``: exact, the default for the
    Pinocchio backend; ``"fd"``: central differences). Distinct fixed
    points are all reported: passive cycles (``|speed mismatch| <= max_speed_mismatch``, m/s)
    first, then by ``|speed mismatch|``; ``success`` means a passive cycle was found.
    ``backend`` (``"auto"``, the default, ``"python"``, ``"compiled"``, ``"generated"``) says which
    engine evaluates the return maps (``hopper_pin.engine.backend_name``).
    """
    _check_arguments(speed, max_speed_mismatch, monodromy, analysis)
    fixed = {"xdot": float(speed), **{k: float(v) for k, v in (fix or {}).items() if k != "xdot"}}
    backend = backend_name(backend)
    tol = tolerances
    problem = GaitProblem(
        hopper, tuple(fixed.items()), tuple(free), tol.rtol, tol.atol, tol.fd_rtol, tol.fd_atol,
        backend=dynamics_class(backend), monodromy=monodromy,
    )  # fmt: skip
    settings = {
        "speed": speed, "fixed": fixed, "free": list(free), **asdict(solver), **asdict(tolerances),
        "analysis": analysis, "max_speed_mismatch": max_speed_mismatch, "monodromy": monodromy, "backend": backend,
        "contact": "bilateral",
    }  # fmt: skip
    starts: list[tuple[str, np.ndarray]] = []
    if guess is not None:
        starts.append(("guess", _with_fixed(hopper, guess, fixed)))
    elif hopper.guess is not None:
        starts.append(("stored", _with_fixed(hopper, hopper.guess, fixed)))
    search = _Search(problem, solver, analysis, max_speed_mismatch)
    for origin, x0 in starts:
        search.attempt(origin, x0)
    if not any(fp.passive for fp in search.found) and guess is None:
        points, norms = scan(problem, scan_grid or ScanGrid(), executor, progress)
        for x0, n in zip(points[:scan_candidates], norms[:scan_candidates]):
            if np.isfinite(n):
                search.attempt("scan", x0)
    found, tried = search.found, search.tried
    found.sort(key=lambda fp: (not fp.passive, abs(fp.speed_mismatch), fp.residual_check))
    cycles = [fp for fp in found if fp.passive]
    status, msg = _outcome(found, cycles, tried, max_speed_mismatch)
    return GaitResult(
        bool(cycles), status, msg, hopper.name, hopper.source, dict(hopper.values), settings, found, tried,
        hopper.spec.to_json(), hopper.units, __version__, dict(zip(hopper.layout.names, hopper.state_units)),
    )  # fmt: skip


def _check_arguments(speed: float, max_speed_mismatch: float, monodromy: str, analysis: str) -> None:
    if not abs(speed) <= MAX_SPEED:
        raise InputError(f"speed: expected a forward speed of at most {MAX_SPEED:g} m/s in size, got {speed}")
    if not max_speed_mismatch >= 0:
        raise InputError(f"max_speed_mismatch: expected a number >= 0 (m/s), got {max_speed_mismatch}")
    if monodromy not in MONODROMY_METHODS:
        raise InputError(f"monodromy: expected one of {', '.join(MONODROMY_METHODS)}, got {monodromy!r}")
    if analysis not in ANALYSES:
        raise InputError(f"analysis: expected one of {', '.join(ANALYSES)}, got {analysis!r}")


class _Search:
    """Newton from one start after another: the distinct fixed points found (analysed) and
    every start tried."""

    def __init__(self, problem: GaitProblem, solver: NewtonOptions, analysis, max_speed_mismatch) -> None:
        self.problem, self.solver = problem, solver
        self.analysis, self.max_speed_mismatch = analysis, max_speed_mismatch
        self.found: list[FixedPoint] = []
        self.tried: list[dict] = []

    def attempt(self, origin: str, x0: np.ndarray) -> None:
        problem = self.problem
        solve = newton_free_parameter if problem.free_parameters else newton
        o = self.solver
        res = solve(problem, problem.unknowns(x0), rho=o.rho, tol=o.tol, max_iter=o.max_iter, eps=o.eps)
        self.tried.append(
            {
                "origin": origin,
                "start": x0.tolist(),
                "status": str(res.status),
                "message": res.message,
                "nfev": res.nfev,
            }
        )
        if res.success and not any(np.abs(fp.newton.u - res.u).max() < 1e-6 for fp in self.found):
            fp = analyse(problem, res, self.solver.eps, self.analysis, self.max_speed_mismatch)
            if problem.free_parameters:
                fp = replace(fp, parameter_change=self._parameter_change(res))
            self.found.append(fp)

    def _parameter_change(self, res: NewtonResult) -> dict:
        """The free parameters' relative change at tolerances :data:`TIGHTER` times tighter
        (down to solve_ivp's floor), Newton starting from ``res``."""
        p, o = self.problem, self.solver
        tight = replace(p, rtol=max(p.rtol / TIGHTER, RTOL_MIN), atol=p.atol / TIGHTER)
        again = newton_free_parameter(tight, res.u, rho=o.rho, tol=o.tol, max_iter=o.max_iter, eps=o.eps)
        before, after = p.parameters(res.u), tight.parameters(again.u)
        return {
            name: (abs(after[name] - v) / max(abs(v), 1e-300) if again.success else None)
            for name, v in before.items()
        }


def _outcome(
    found: list[FixedPoint], cycles: list[FixedPoint], tried: list[dict], max_speed_mismatch: float
) -> tuple[str, str]:
    """The search's status and message."""
    bound = f"|speed mismatch| <= {max_speed_mismatch:g} m/s"
    if cycles:
        return "found", (
            f"found {len(cycles)} passive cycle(s) ({bound}) among {len(found)} fixed point(s); "
            f"best residual {cycles[0].residual_check:.1e}"
        )
    if found:
        return "not_passive", (
            f"no passive cycle: {len(found)} fixed point(s) of the map, none with {bound} "
            f"(smallest {abs(found[0].speed_mismatch):.3g} m/s)"
        )
    return "not_found", f"no fixed point from {len(tried)} start(s): " + "; ".join(
        f"{t['origin']}: {t['status']}" for t in tried
    )


def _with_fixed(hopper: Hopper, apex: np.ndarray, fixed: dict[str, float]) -> np.ndarray:
    x = np.array(apex, dtype=float)
    if x.shape != (hopper.layout.section_size,):
        names = ",".join(hopper.layout.section_names)
        raise InputError(f"guess: expected {hopper.layout.section_size} numbers {names}, got shape {x.shape}")
    for name, value in fixed.items():
        x[hopper.layout.index(name)] = value
    return x


def analyse(
    problem: GaitProblem,
    res: NewtonResult,
    eps: float,
    analysis: Analysis = "full",
    max_speed_mismatch: float = DEFAULT_MAX_SPEED_MISMATCH,
) -> FixedPoint:
    """The fixed point of a converged Newton run with the analysis asked for. A point of the
    monodromy's finite differences that falls leaves ``eigen`` None and says so in
    ``monodromy.message``."""
    apex = problem.apex(res.u)
    params = problem.parameters(res.u)
    dyn = problem.dynamics(res.u)
    check = problem.map(apex, params)
    layout = dyn.layout
    if check.apex is None:
        residual = mismatch = change = float("inf")
    else:
        residual = float(np.abs(problem.equations(apex, check.apex)).max())
        k = layout.index("xdot")
        mismatch = float(check.apex[k] - apex[k])
        change = float(check.simulation.steps[-1].apex.energy_after - apex_energy(dyn, apex))
    fp = FixedPoint(
        apex=apex,
        parameters=params,
        newton=res,
        residual_check=residual,
        speed_mismatch=mismatch,
        energy_change=change,
        passive=bool(abs(mismatch) <= max_speed_mismatch),
        full_state=dyn.layout.full(apex),
        names=dyn.layout.section_names,
        state_names=dyn.layout.names,
    )
    if analysis == "fixed_point":
        return fp
    mono = problem.map.jacobian(apex, params, check=True, eps=eps)
    eig = eigen_analysis(mono.matrix, mono.check, energy_gradient(dyn, apex)) if mono.success else None
    if analysis == "stability":
        return replace(fp, monodromy=mono, eigen=eig)
    one = simulate(dyn, apex, 1, rtol=problem.rtol, atol=problem.atol, record=True)
    survival = simulate(dyn, apex, SURVIVAL_CAP, rtol=problem.rtol, atol=problem.atol)
    return replace(
        fp,
        monodromy=mono,
        eigen=eig,
        measures=cycle_measures(dyn, one) if one.steps else None,
        steps_survived=len(survival.steps),
        fall_reason=None if survival.fall is None else survival.fall.reason,
    )

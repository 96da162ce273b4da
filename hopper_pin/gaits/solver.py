"""Newton's method on the apex Poincare map and the monodromy matrix (paper, "Gait search").

Unknowns are the free apex coordinates plus any free model parameters; equations are
``P_i(x) - x_i`` for the free coordinates plus, for each free parameter, one fixed coordinate's
equation put back (by default ``xdot``: a free hip stiffness makes the cycle lose no energy).
Newton (``gaits/newton_method.py``, the package's one iteration): ``[I - DP] dx =
P(x) - x``, ``x += rho dx``, with the step halved while a trial point falls or does not lower the
residual.

The Jacobians are central differences of ``P`` integrated at ``fd_rtol``/``fd_atol`` (default
1e-10/1e-12, tighter than the map itself), so that the differences over ``2 eps`` are not
integration noise: at the CHLS cycle ``DP`` at rtol 1e-8 carries 2e-6 relative noise, at 1e-10 it
agrees with 1e-12 and 1e-13 to 2e-8 (``scripts/check_monodromy.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np

from hopper_pin.dynamics.terms import Dynamics
from hopper_pin.engine.compiled import backend as default_backend
from hopper_pin.errors import InputError
from hopper_pin.gaits.newton_method import (
    Backtracking,
    NewtonResult,
    NewtonStatus,
    counted_central_jacobian,
    iterate,
    max_iter_message,
)
from hopper_pin.maps.poincare import ApexMap, parameter_steps
from hopper_pin.model.hopper import Hopper
from hopper_pin.model.varied import numeric_parameters
from hopper_pin.settings import DEFAULT_ATOL, DEFAULT_EPS, DEFAULT_RTOL, FD_ATOL, FD_RTOL


@dataclass(frozen=True)
class GaitProblem:
    """A fixed-point problem: which apex coordinates are fixed, which parameters are free.

    ``fixed`` maps apex coordinate names to their values (default: ``xdot`` at the speed);
    ``free_parameters`` are registry parameter names (``hopper.registry``).
    """

    hopper: Hopper
    fixed: tuple[tuple[str, float], ...]
    free_parameters: tuple[str, ...] = ()
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    fd_rtol: float = FD_RTOL
    fd_atol: float = FD_ATOL
    backend: Callable[[Hopper], Dynamics] | None = None
    """Builds the dynamics of a hopper: None is the default backend (``compiled.backend()``:
    the compiled core where it imports); :class:`~hopper_pin.dynamics.closed_form_reference.ClosedFormDynamics` for
    comparisons."""
    steps: int = 1
    """Apex-to-apex steps of one map evaluation (``k`` for a period-k orbit)."""
    monodromy: str | None = None
    """How Newton's Jacobian is computed: ``"variational"`` (the exact ``DP``; parameter columns by
    central differences) or ``"fd"`` (central differences of the residual); None as the
    :class:`~hopper_pin.maps.ApexMap` chooses (variational on a Pinocchio backend)."""
    map: ApexMap = field(init=False, compare=False, repr=False)
    """The return map the problem evaluates."""

    def __post_init__(self) -> None:
        if self.backend is None:
            object.__setattr__(self, "backend", default_backend())
        object.__setattr__(
            self,
            "map",
            ApexMap(
                self.hopper,
                backend=self.backend,
                rtol=self.rtol,
                atol=self.atol,
                fd_rtol=self.fd_rtol,
                fd_atol=self.fd_atol,
                steps=self.steps,
                method=self.monodromy,
            ),
        )
        object.__setattr__(self, "monodromy", self.map.method)
        layout = self.hopper.layout
        for name, _ in self.fixed:
            layout.index(name)
        numeric = numeric_parameters(self.hopper)
        for p in self.free_parameters:
            if p not in numeric:
                raise InputError(f"--free {p}: expected a numeric parameter, one of {', '.join(numeric)}")
        if len(self.free_parameters) > len(self.fixed):
            raise InputError(
                f"{len(self.free_parameters)} free parameter(s) need as many fixed apex coordinates, got {len(self.fixed)}"
            )

    @property
    def free_coordinates(self) -> tuple[str, ...]:
        fixed = {n for n, _ in self.fixed}
        return tuple(n for n in self.hopper.layout.section_names if n not in fixed)

    @property
    def equation_names(self) -> tuple[str, ...]:
        return self.free_coordinates + tuple(n for n, _ in self.fixed[: len(self.free_parameters)])

    def apex(self, u: np.ndarray) -> np.ndarray:
        """The apex section state from the unknowns."""
        layout = self.hopper.layout
        x = np.empty(layout.section_size)
        for name, value in self.fixed:
            x[layout.index(name)] = value
        for name, value in zip(self.free_coordinates, u):
            x[layout.index(name)] = value
        return x

    def unknowns(self, apex: np.ndarray, params: Sequence[float] | None = None) -> np.ndarray:
        """Unknown vector from an apex section state and free parameter values."""
        coords = [apex[self.hopper.layout.index(n)] for n in self.free_coordinates]
        if params is None:
            params = [float(self.hopper.value(p)) for p in self.free_parameters]
        return np.array(coords + list(params), dtype=float)

    def parameters(self, u: np.ndarray) -> dict[str, float]:
        """The free parameters' values in the unknowns ``u``."""
        return dict(zip(self.free_parameters, map(float, u[len(self.free_coordinates) :])))

    def dynamics(self, u: np.ndarray) -> Dynamics:
        return self.map.dynamics(self.parameters(u))

    def residual(self, u: np.ndarray, fd: bool = False) -> np.ndarray | None:
        """``P(x) - x`` on the equations, or None when the hopper falls; ``fd`` integrates at
        the finite-difference tolerances."""
        x = self.apex(u)
        rtol, atol = (self.fd_rtol, self.fd_atol) if fd else (self.rtol, self.atol)
        value = self.map(x, self.parameters(u), rtol=rtol, atol=atol).apex
        return None if value is None else self.equations(x, value)

    def equations(self, x: np.ndarray, value: np.ndarray) -> np.ndarray:
        """``P(x) - x`` on the equations, from the section state ``x`` and ``value = P(x)``."""
        index = self.hopper.layout.index
        return np.array([value[index(n)] - x[index(n)] for n in self.equation_names])

    def jacobian(self, u: np.ndarray, eps: float) -> tuple[np.ndarray | None, int]:
        """``d(P(x) - x)/du`` on the equations and the return-map evaluations it took (None when
        a point falls)."""
        if self.monodromy == "fd":
            return counted_central_jacobian(partial(self.residual, fd=True), u, self.steps_for(u, eps))
        tolerances = (self.fd_rtol, self.fd_atol)
        mono = self.map.jacobian(
            self.apex(u), self.parameters(u), self.free_parameters, eps=eps, tolerances=tolerances
        )
        if not mono.success:
            return None, mono.evaluations
        index = self.hopper.layout.index
        rows = [index(n) for n in self.equation_names]
        cols = [index(n) for n in self.free_coordinates]
        D = mono.matrix[np.ix_(rows, cols)] - np.eye(self.hopper.layout.section_size)[np.ix_(rows, cols)]
        return np.hstack((D, mono.parameter_jacobian[rows])), mono.evaluations

    def steps_for(self, u: np.ndarray, eps: float) -> np.ndarray:
        """Finite-difference steps of the unknowns: ``eps`` for coordinates, scaled for parameters."""
        n = len(self.free_coordinates)
        return np.concatenate((np.full(n, eps), parameter_steps(u[n:], eps)))


def newton(
    problem: GaitProblem,
    u0: np.ndarray,
    *,
    rho: float = 1.0,
    tol: float = 1e-10,
    max_iter: int = 30,
    eps: float = DEFAULT_EPS,
    max_halvings: int = 12,
) -> NewtonResult:
    """Find ``u`` with ``max|P(x(u)) - x(u)| < tol`` on the problem's equations.

    The Jacobian is ``problem.jacobian(u, eps)``: central differences of the residual at the
    problem's finite-difference tolerances with steps ``problem.steps_for(u, eps)``, or the
    variational ``DP`` (``problem.monodromy``); steps are damped by :class:`Backtracking` (the
    package's one Newton iteration, ``gaits/newton_method.py``'s ``iterate``). ``status`` is
    a :class:`NewtonStatus`.
    """
    if not 0 < rho <= 1:
        raise InputError(f"rho must be in (0, 1], got {rho}")
    if not tol > 0 or max_iter < 0 or not eps > 0:
        raise InputError(
            f"tol and eps must be positive and max_iter >= 0, got tol={tol}, eps={eps}, max_iter={max_iter}"
        )
    jacobian = partial(problem.jacobian, eps=eps)
    return iterate(
        problem.residual, jacobian, u0, tol=tol, max_iter=max_iter, rule=Backtracking(rho, max_halvings)
    )


class _FixedParameterBranch:
    """``g(p)``, the put-back equation's residual on the branch of fixed points with the free
    parameter held at ``p``, each solved by :func:`newton` from ``coords`` (the last branch point's
    coordinates); ``nfev`` counts the return maps."""

    def __init__(self, problem: GaitProblem, coords: np.ndarray, rho, tol, max_iter, eps) -> None:
        self.problem, self.coords = problem, coords
        self.rho, self.tol, self.max_iter, self.eps = rho, tol, max_iter, eps
        self.nfev = 0

    def __call__(self, p: float) -> tuple[float | None, np.ndarray | None]:
        """``g(p)`` and the branch point (None, None where the fixed point is not found)."""
        problem, n = self.problem, len(self.problem.free_coordinates)
        fixed_problem = replace(
            problem,
            hopper=problem.hopper.with_parameters({problem.free_parameters[0]: p}),
            free_parameters=(),
        )
        res = newton(
            fixed_problem, self.coords, rho=self.rho, tol=self.tol, max_iter=self.max_iter, eps=self.eps
        )
        self.nfev += res.nfev
        if not res.success:
            return None, None
        full = problem.residual(np.append(res.u, p))
        self.nfev += 1
        if full is None:
            return None, None
        return float(full[n]), np.append(res.u, p)


def _parabola_step(
    g_minus: float, g: float, g_plus: float, h: float, tol: float
) -> tuple[float, bool, float]:
    """The move of ``p`` from the parabola through ``g`` at ``p - h``, ``p``, ``p + h``: to its
    vertex at a tangency (a maximum at most ``tol``) or where it has no root, else to its nearest
    root; clipped to 25 ``h``. Also whether it is a tangency, and the discriminant."""
    a = (g_plus - 2 * g + g_minus) / (2 * h * h)
    b = (g_plus - g_minus) / (2 * h)
    vertex = -b / (2 * a) if a != 0.0 else None
    at_vertex = None if vertex is None else g + b * vertex / 2  # g - b^2 / (4a)
    disc = b * b - 4 * a * g
    tangency = a < 0 and at_vertex <= tol
    if tangency or (vertex is not None and disc < 0):
        dp = vertex
    elif a == 0.0:
        dp = -g / b
    else:
        dp = min(((-b + np.sqrt(disc)) / (2 * a), (-b - np.sqrt(disc)) / (2 * a)), key=abs)
    return float(np.clip(dp, -25 * h, 25 * h)), tangency, disc


def _stopped(
    name: str, p: float, g: float, dp: float, tangency: bool, disc: float, tol: float, small: float, it: int
) -> tuple[NewtonStatus, str] | None:
    """How the search ends after a move ``dp`` smaller than ``small``: at a root or the tangency
    (``|g| < tol``), or at a maximum of ``g`` short of zero; None while it goes on."""
    if abs(dp) >= small:
        return None
    if abs(g) < tol:
        kind = "the tangency (energy balance at its maximum)" if tangency else "a root"
        return (
            NewtonStatus.CONVERGED,
            f"{name} = {p:.9g} at {kind}: |g| = {abs(g):.2e} < tol {tol:.0e} after {it} iteration(s)",
        )
    if tangency or disc < 0:
        return NewtonStatus.NO_ROOT, (
            f"the put-back equation has its maximum {g:.3e} at {name} = {p:.9g}, not 0: no such "
            "cycle nearby, or integration drift above tol (tighten --rtol/--atol)"
        )
    return None


def newton_free_parameter(
    problem: GaitProblem,
    u0: np.ndarray,
    *,
    rho: float = 1.0,
    tol: float = 1e-10,
    max_iter: int = 30,
    eps: float = DEFAULT_EPS,
    step: float = 0.01,
    inner_max_iter: int = 30,
    xtol: float = 1e-7,
) -> NewtonResult:
    """Solve a problem with one free parameter ``p`` along the branch of fixed points.

    The augmented Newton system is degenerate here: a fixed coordinate's equation put back (the
    ``xdot`` equation, i.e. the energy balance) is ``g(p) = -c (p - p*)^2`` near an energy
    conserving cycle, because both losses (impact, liftoff reset) are squares, so the cycle is a
    tangency and the Jacobian is singular there; worse, ``|g| < tol`` holds on a whole band
    ``|p - p*| < sqrt(tol / c)`` (for CHLS about 1e-3 Nm/rad), so "the first ``p`` with a small
    residual" is not reproducible. The well-posed condition at a tangency is ``g'(p) = 0``.

    For each ``p`` the regular problem with ``p`` fixed is solved by :func:`newton` (the
    corrector); ``g`` is sampled at ``p`` and ``p +- h`` (``h`` from ``step |p|`` down to
    ``1e-3 |p|``, which keeps integration noise in the vertex below 1e-6) and ``p`` moves to the
    vertex of the interpolating parabola when its value there is at most ``tol`` (a tangency),
    else to the parabola's nearest root (a transversal crossing). It stops when the move is
    below ``xtol * max(1, |p|)`` and ``|g| < tol`` (``converged``), or when the move is that small
    but ``g`` at the vertex stays below ``-tol`` (``no_root``: the energy balance has a maximum
    short of zero). ``residuals`` are ``|g|`` per iterate, ``steps`` the moves of ``p``.
    """
    if len(problem.free_parameters) != 1:
        raise InputError("newton_free_parameter needs exactly one free parameter")
    n = len(problem.free_coordinates)
    branch = _FixedParameterBranch(problem, np.asarray(u0[:n], float), rho, tol, inner_max_iter, eps)
    name = problem.free_parameters[0]
    p = float(u0[n])
    g, u = branch(p)
    norms: list[float] = []
    taken: list[float] = []

    def result(status: NewtonStatus, message: str, it: int) -> NewtonResult:
        ok = status is NewtonStatus.CONVERGED
        return NewtonResult(u, ok, status, message, it, branch.nfev, tuple(norms), tuple(taken))

    if g is None:
        u = np.asarray(u0, float)
        return result(NewtonStatus.FALLS, f"no fixed point with {name} = {p:g} to start from", 0)
    branch.coords = u[:n]
    norms.append(abs(g))
    scale = max(abs(p), 1.0)
    h, h_min = step * scale, 1e-3 * scale
    for it in range(max_iter):
        g_minus, _ = branch(p - h)
        g_plus, _ = branch(p + h)
        branch.coords = u[:n]
        if g_minus is None or g_plus is None:
            h *= 0.5
            continue
        dp, tangency, disc = _parabola_step(g_minus, g, g_plus, h, tol)
        g_new, u_new = branch(p + dp)
        if g_new is None:
            h *= 0.5
            continue
        p, g, u = p + dp, g_new, u_new
        branch.coords = u[:n]
        norms.append(abs(g))
        taken.append(dp)
        scale = max(abs(p), 1.0)
        stop = _stopped(name, p, g, dp, tangency, disc, tol, xtol * scale, it + 1)
        if stop is not None:
            return result(*stop, it + 1)
        h = max(min(h, 4 * abs(dp)), h_min)
    msg = max_iter_message(norms, tol, max_iter)
    return result(NewtonStatus.MAX_ITER, msg, max_iter)

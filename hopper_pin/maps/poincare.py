"""The apex Poincare map ``P`` and its Jacobians behind one seam, the :class:`ReturnMap` protocol.

A return map takes an apex section state (the order of ``layout.section_names``; for the paper's
models ``[z, theta, phi, xdot, thetadot, phidot]``) and optional parameter values (registry
names) to the section state ``steps`` apexes later. A fall is reported in the result
(``apex is None``), never raised. Its Jacobians come as a :class:`Monodromy`: ``DP`` with
respect to the state and ``dP/dp`` with respect to chosen parameters.

:class:`ApexMap` is the map of the hybrid simulation (``hybrid.simulate``); its Jacobians are
central differences integrated at the tighter ``fd_rtol``/``fd_atol`` (default 1e-10/1e-12), so
that differences over ``2 eps`` are not integration noise (``scripts/check_monodromy.py``). The
step of column ``j`` is ``eps`` for a section coordinate (SI units, where 1 is the natural
scale of lengths, angles and rates) and ``eps * max(1, |p|)`` for a parameter ``p`` (a leg
stiffness of 3000 N/m gets a step of 3e-3).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol, runtime_checkable

import numpy as np

from hopper_pin.dynamics.terms import Dynamics, PinocchioDynamics
from hopper_pin.engine.compiled import backend as default_backend
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.hybrid.events import Fall
from hopper_pin.hybrid.simulation import (
    Simulation,
    collapsed_leg_length,
    simulate,
)
from hopper_pin.hybrid.variational import Perturbed, variational_monodromy
from hopper_pin.model.hopper import Hopper
from hopper_pin.model.layout import StateLayout
from hopper_pin.model.varied import SPEED_COORDINATE, is_section_coordinate
from hopper_pin.settings import (
    DEFAULT_ATOL,
    DEFAULT_EPS,
    DEFAULT_MONODROMY,
    DEFAULT_RTOL,
    FD_ATOL,
    FD_RTOL,
    MONODROMY_METHODS,
    VARIATIONAL_ATOL,
    VARIATIONAL_RTOL,
    check_tolerances,
)

VARIATIONAL_PARAMETER_STEP = 1e-5
"""Relative step of the models at ``p +- h`` whose difference gives the explicit ``df/dp``."""
"""How a Monodromy's ``DP`` is computed: the variational equations with saltation matrices
(``variational.py``; Pinocchio backends only) or central differences of the map."""
CHECK_FACTOR = 10.0
"""The error estimate of a finite-difference monodromy compares steps ``eps`` and ``10 eps``."""


@dataclass(frozen=True)
class MapValue:
    """``P(x)``: the section state ``steps`` apexes later, or None with the simulation that fell."""

    apex: np.ndarray | None
    simulation: Simulation

    @property
    def fall(self) -> Fall | None:
        return self.simulation.fall


@dataclass(frozen=True)
class Monodromy:
    """Jacobians of a return map at one point, or why they could not be computed.

    ``matrix`` is ``DP`` (section size squared), ``parameter_jacobian`` is ``dP/dp``
    (section size x len(parameters)), columns in the order of ``parameters``. ``error`` estimates
    the largest error of an entry of ``matrix`` (``max |DP(eps) - DP(10 eps)|`` for finite
    differences; None when not estimated), and ``check`` is that second matrix (for eigenvalue
    error estimates). ``evaluations`` counts return-map evaluations. When a perturbed point
    falls, ``status`` is ``"falls"``, the matrices are None and ``fall`` says how.
    """

    matrix: np.ndarray | None
    parameter_jacobian: np.ndarray | None
    parameters: tuple[str, ...]
    method: str
    error: float | None
    evaluations: int
    steps: tuple[float, ...] = ()
    """Finite-difference step of each column (state columns, then parameter columns)."""
    check: np.ndarray | None = field(default=None, repr=False)
    status: str = "ok"
    message: str = ""
    fall: Fall | None = None

    @property
    def success(self) -> bool:
        return self.status == "ok"


@runtime_checkable
class ReturnMap(Protocol):
    """What searches, continuation, atlases and controllers need from a return map."""

    layout: StateLayout

    def __call__(self, x: np.ndarray, parameters: Mapping[str, float] | None = None) -> MapValue:
        """The map at section state ``x`` with ``parameters`` (registry name -> value) set."""

    def jacobian(
        self,
        x: np.ndarray,
        parameters: Mapping[str, float] | None = None,
        wrt: Sequence[str] = (),
        *,
        check: bool = False,
    ) -> Monodromy:
        """``DP`` at ``x`` and ``dP/dp`` for the parameters named in ``wrt``; ``check`` asks for
        an error estimate."""


def central_jacobian(
    f: Callable[[np.ndarray], np.ndarray | None], u: np.ndarray, steps: float | Sequence[float]
) -> tuple[np.ndarray | None, int]:
    """Central differences ``(f(u + h_j e_j) - f(u - h_j e_j)) / (2 h_j)`` with ``h_j = steps[j]``
    (or one ``steps`` for every column); ``(None, j)`` when ``f`` fails (returns None) on
    column ``j``, else ``(matrix, len(u))``."""
    u = np.asarray(u, dtype=float)
    h = np.broadcast_to(np.asarray(steps, dtype=float), u.shape)
    cols = []
    for j in range(len(u)):
        e = np.zeros(len(u))
        e[j] = h[j]
        plus = f(u + e)
        minus = f(u - e) if plus is not None else None
        if plus is None or minus is None:
            return None, j
        cols.append((plus - minus) / (2.0 * h[j]))
    return np.column_stack(cols), len(u)


def parameter_steps(values: Sequence[float], eps: float) -> np.ndarray:
    """Finite-difference steps of parameter columns: ``eps * max(1, |p|)``."""
    return eps * np.maximum(1.0, np.abs(np.asarray(values, dtype=float)))


class ApexMap:
    """The apex return map of a hopper, simulated with one dynamics backend.

    ``steps`` apex-to-apex steps make one map evaluation (``steps=k`` for period-k orbits).
    Dynamics are built once per set of parameter values (``backend(hopper.with_parameters(...))``)
    and kept for the last 64 sets. ``backend`` None is the default (``compiled.backend()``: the
    compiled core where it imports, else :class:`PinocchioDynamics`). ``method`` is how the
    Jacobians are computed (:data:`~hopper_pin.settings.MONODROMY_METHODS`); None: the
    variational equations (``settings.DEFAULT_MONODROMY``) on a Pinocchio backend, central
    differences on any other.
    """

    def __init__(
        self,
        hopper: Hopper,
        *,
        backend: Callable[[Hopper], Dynamics] | None = None,
        rtol: float = DEFAULT_RTOL,
        atol: float = DEFAULT_ATOL,
        fd_rtol: float = FD_RTOL,
        fd_atol: float = FD_ATOL,
        eps: float = DEFAULT_EPS,
        steps: int = 1,
        dynamics: Dynamics | None = None,
        method: str | None = None,
        threads: int = 1,
    ) -> None:
        backend = default_backend() if backend is None else backend
        if method is None:
            method = DEFAULT_MONODROMY if _pinocchio(backend) else "fd"
        if method not in MONODROMY_METHODS:
            raise InputError(
                f"monodromy method: expected one of {', '.join(MONODROMY_METHODS)}, got {method!r}"
            )
        if method == "variational" and not _pinocchio(backend):
            raise InputError("monodromy method variational: needs the Pinocchio backend; use fd")
        self.method = method
        if steps < 1:
            raise ValueError(f"steps: expected a whole number >= 1, got {steps}")
        if not eps > 0:
            raise ValueError(f"eps: expected a positive step, got {eps}")
        self.hopper, self.backend, self.layout = hopper, backend, hopper.layout
        self.rtol, self.atol, self.fd_rtol, self.fd_atol = rtol, atol, fd_rtol, fd_atol
        if threads < 1:
            raise ValueError(f"threads: expected a whole number >= 1, got {threads}")
        self.eps, self.steps, self.threads = eps, steps, threads
        self._cache: dict[tuple, Dynamics] = {} if dynamics is None else {(): dynamics}

    @classmethod
    def of(cls, dyn: Dynamics, **options) -> ApexMap:
        """The map of an existing dynamics object (its backend is ``type(dyn)``)."""
        return cls(dyn.hopper, backend=type(dyn), dynamics=dyn, **options)

    def dynamics(self, parameters: Mapping[str, float] | None = None) -> Dynamics:
        """The dynamics with ``parameters`` set (HopperModelError for an unknown name)."""
        key = tuple(sorted((k, float(v)) for k, v in (parameters or {}).items()))
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = self.backend(self.hopper.with_parameters(dict(key)) if key else self.hopper)
        return self._cache[key]

    def __call__(
        self,
        x: np.ndarray,
        parameters: Mapping[str, float] | None = None,
        *,
        rtol: float | None = None,
        atol: float | None = None,
    ) -> MapValue:
        sim = simulate(
            self.dynamics(parameters),
            x,
            self.steps,
            rtol=self.rtol if rtol is None else rtol,
            atol=self.atol if atol is None else atol,
        )
        return MapValue(sim.apexes[-1] if sim.success else None, sim)

    def batch(
        self,
        X: np.ndarray,
        parameters: Mapping[str, float] | None = None,
        *,
        rtol: float | None = None,
        atol: float | None = None,
    ) -> np.ndarray:
        """``P`` at every row of ``X`` (N, section size): (N, section size), a row of NaN where
        the point falls. On the compiled core this is one call that runs on ``threads`` threads
        without the GIL (in chunks, so that Ctrl-C is seen between them); else one map a row."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        rtol = self.rtol if rtol is None else rtol
        atol = self.atol if atol is None else atol
        engine = self.dynamics(parameters).engine
        if engine is None:
            out = np.full(X.shape, np.nan)
            for i, row in enumerate(X):
                value = self(row, parameters, rtol=rtol, atol=atol).apex
                if value is not None:
                    out[i] = value
            return out
        if X.shape[1:] != (self.layout.section_size,):
            raise ValueError(f"X: expected rows of {self.layout.section_size} entries, got shape {X.shape}")
        check_tolerances(rtol, atol)
        return engine.apex_batch(X, self.steps, rtol, atol, collapsed_leg_length(self.hopper), self.threads)

    def jacobian(
        self,
        x: np.ndarray,
        parameters: Mapping[str, float] | None = None,
        wrt: Sequence[str] = (),
        *,
        check: bool = False,
        eps: float | None = None,
        method: str | None = None,
        tolerances: tuple[float, float] | None = None,
    ) -> Monodromy:
        """``method`` (default the map's): ``"fd"``, central differences at ``fd_rtol``/``fd_atol``,
        with ``check`` also at ten times the steps for the error estimate; ``"variational"``, the
        variational equations at 1e-12 (parameter columns from the same integration), with
        ``check`` the central differences as the error estimate (the distance between the two);
        ``tolerances`` ``(rtol, atol)`` override the variational integration's 1e-12/1e-14.
        ``"speed"`` in ``wrt`` is the forward speed of the section (``model.varied``): its column
        is ``DP``'s ``xdot``."""
        wrt = tuple(wrt)
        if any(map(is_section_coordinate, wrt)):
            rest = tuple(p for p in wrt if not is_section_coordinate(p))
            mono = self.jacobian(
                x, parameters, rest, check=check, eps=eps, method=method, tolerances=tolerances
            )
            if not mono.success:
                return replace(mono, parameters=wrt)
            columns = iter(mono.parameter_jacobian.T)
            k = self.layout.index(SPEED_COORDINATE)
            pj = np.column_stack(
                [mono.matrix[:, k] if is_section_coordinate(p) else next(columns) for p in wrt]
            )
            return replace(mono, parameters=wrt, parameter_jacobian=pj)
        if (method or self.method) == "variational":
            return self._variational(np.asarray(x, dtype=float), parameters, wrt, check, eps, tolerances)
        x = np.asarray(x, dtype=float)
        base = dict(parameters or {})
        p0 = np.array([float(base.get(p, self.hopper.value(p))) for p in wrt])
        u0 = np.concatenate((x, p0))
        n = len(x)
        eps = self.eps if eps is None else eps
        steps = np.concatenate((np.full(n, eps), parameter_steps(p0, eps)))
        evaluations = 0
        last: list[MapValue] = []

        def f(u: np.ndarray) -> np.ndarray | None:
            nonlocal evaluations
            evaluations += 1
            values = {**base, **dict(zip(wrt, map(float, u[n:])))}
            value = self(u[:n], values, rtol=self.fd_rtol, atol=self.fd_atol)
            last[:] = [value]
            return value.apex

        if not wrt and self.dynamics(parameters).engine is not None:
            batched = self._batched_fd(x, base, eps, check)
            if batched is not None:
                return batched
        names = self.layout.section_names + wrt
        matrices = []
        for scale in (1.0, CHECK_FACTOR) if check else (1.0,):
            d, j = central_jacobian(f, u0, scale * steps)
            if d is None:
                fall = last[0].fall
                message = (
                    f"the point {names[j]} +- {scale * steps[j]:.1e} falls ({fall.reason}); use a smaller eps"
                )
                return Monodromy(
                    None, None, wrt, "fd", None, evaluations, tuple(steps),
                    status="falls", message=message, fall=fall,
                )  # fmt: skip
            matrices.append(d)
        d = matrices[0]
        error = float(np.abs(d - matrices[1]).max()) if check else None
        return Monodromy(
            d[:, :n], d[:, n:], wrt, "fd", error, evaluations, tuple(steps),
            check=matrices[1][:, :n] if check else None,
        )  # fmt: skip

    def _batched_fd(self, x, parameters, eps, check) -> Monodromy | None:
        """The finite-difference ``DP`` from one batch of maps (None when a point falls: the
        column-by-column path then finds and reports which)."""
        n = len(x)
        scales = (1.0, CHECK_FACTOR) if check else (1.0,)
        rows = [x + sign * scale * eps * e for scale in scales for e in np.eye(n) for sign in (1.0, -1.0)]
        out = self.batch(np.array(rows), parameters, rtol=self.fd_rtol, atol=self.fd_atol)
        if not np.isfinite(out).all():
            return None
        matrices = [
            (
                (out[2 * n * k : 2 * n * (k + 1) : 2] - out[2 * n * k + 1 : 2 * n * (k + 1) : 2])
                / (2 * s * eps)
            ).T
            for k, s in enumerate(scales)
        ]
        d = matrices[0]
        error = float(np.abs(d - matrices[1]).max()) if check else None
        return Monodromy(
            d, np.zeros((n, 0)), (), "fd", error, len(rows), tuple(np.full(n, eps)),
            check=matrices[1] if check else None,
        )  # fmt: skip

    def _variational(self, x, parameters, wrt, check, eps, tolerances) -> Monodromy:
        rtol, atol = tolerances or (VARIATIONAL_RTOL, VARIATIONAL_ATOL)
        base = dict(parameters or {})
        around = []
        for name in wrt:
            p = float(base.get(name, self.hopper.value(name)))
            h = float(parameter_steps([p], VARIATIONAL_PARAMETER_STEP)[0])
            try:
                models = (self.dynamics({**base, name: p + h}), self.dynamics({**base, name: p - h}))
                weights = (0.5, -0.5)
            except HopperModelError:  # p at a bound (a radius or a mass of 0): one-sided
                models = tuple(self.dynamics({**base, name: p + k * h}) for k in (0, 1, 2))
                weights = (-1.5, 2.0, -0.5)
            around.append(Perturbed(name, models, weights, h))
        var = variational_monodromy(
            self.dynamics(parameters), x, rtol, atol, steps=self.steps, parameters=around
        )
        if var.matrix is None:
            message = f"the variational integration falls ({var.fall.reason})"
            return Monodromy(
                None, None, wrt, "variational", None, 1, status="falls", message=message, fall=var.fall
            )
        fd = self.jacobian(x, parameters, eps=eps, method="fd") if check else None  # DP only
        if fd is not None and not fd.success:
            return replace(fd, method="variational", parameters=wrt, evaluations=fd.evaluations + 1)
        error = None if fd is None else float(np.abs(var.matrix - fd.matrix).max())
        return Monodromy(
            var.matrix, var.parameter_jacobian, wrt, "variational", error, 1 + (fd.evaluations if fd else 0),
            tuple(a.h for a in around), check=None if fd is None else fd.matrix,
        )  # fmt: skip


def _pinocchio(backend) -> bool:
    """Whether ``backend`` builds Pinocchio dynamics (which the variational equations need)."""
    return isinstance(backend, type) and issubclass(backend, PinocchioDynamics)


def return_map(
    dyn: Dynamics, apex: np.ndarray, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, steps: int = 1
) -> MapValue:
    """Evaluate the apex return map once (``steps`` apexes on) at integrator tolerances ``rtol``/``atol``."""
    return ApexMap.of(dyn, rtol=rtol, atol=atol, steps=steps)(apex)


def monodromy(
    hopper_or_dyn: Hopper | Dynamics,
    apex: np.ndarray,
    eps: float = DEFAULT_EPS,
    rtol: float = FD_RTOL,
    atol: float = FD_ATOL,
    *,
    check: bool = False,
    steps: int = 1,
    method: str | None = None,
) -> Monodromy:
    """The monodromy ``DP`` at ``apex``: by the variational equations (``method="variational"``,
    at their own tolerances) or by central differences with step ``eps`` integrated at
    ``rtol``/``atol`` (``"fd"``); None as :class:`ApexMap` chooses. ``check`` adds the error
    estimate."""
    options = {"fd_rtol": rtol, "fd_atol": atol, "eps": eps, "steps": steps, "method": method}
    if isinstance(hopper_or_dyn, Hopper):
        return ApexMap(hopper_or_dyn, **options).jacobian(apex, check=check)
    return ApexMap.of(hopper_or_dyn, **options).jacobian(apex, check=check)

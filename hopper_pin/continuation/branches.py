"""Pseudo-arclength continuation of fixed points in one parameter, with special points located.

The problem is ``F(z, lam) = 0`` with ``z`` (n,) the unknowns and ``lam`` the parameter; ``u =
(z, lam)``. From a converged point the tangent ``t`` (a unit null vector of ``[F_z | F_lam]``,
oriented along the branch) predicts ``u + ds t``; the corrector is a chord method on
``[F(w); t . (w - u - ds t)] = 0``. The step grows after easy corrections and halves after
failed ones, within ``[ds_min, ds_max]``.

Special points (AUTO's labels) are detected by a sign change of a test function between two
consecutive points and located by the Illinois method on the arclength, each corrector solve a
point of the branch: ``LP`` (fold: the ``lam`` component of the tangent), ``BP`` (branch point:
the determinant of the augmented Jacobian ``[[F_z, F_lam], [t^T]]``), ``PD`` (period doubling:
``det(DP + I)``, a multiplier through -1), ``NS`` (Neimark-Sacker: ``prod(|mu|^2 - 1)`` over the
complex pairs, compared only between points with as many pairs), ``SC`` (stability change:
``det(DP - I)``, a multiplier through +1 where neither LP nor BP explains it: for a hopper the
multipliers are those of the whole section map, whose ``xdot`` the branch's ``F`` holds fixed).
A change in the number of multipliers outside the unit circle that none of those explains is
labelled ``SC`` too, at the first point after it (not located).

The interface is small so that maps with known answers test it: a :class:`BranchProblem` gives
``residual(u)``, ``jacobian(u) -> (n, n+1)`` and ``multipliers(u)`` (or None when the map fails).
:class:`GaitBranch` is the apex map of a hopper in any registry parameter or the forward speed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
import scipy.linalg

from hopper_pin.errors import InputError
from hopper_pin.gaits.analysis import apex_energy, eigen_analysis, energy_gradient
from hopper_pin.hybrid.simulation import collapsed_leg_length
from hopper_pin.maps.poincare import ApexMap
from hopper_pin.model.hopper import Hopper

CHORD_RATE = 0.5
"""The corrector recomputes the Jacobian when a chord step shrinks by less than this factor."""
CHORD_ITERATIONS = 3
"""Chord iterations allowed per Newton iteration of ``max_corrector``."""
LABELS = ("EP", "LP", "BP", "PD", "NS", "SC", "NG", "EN", "ET", "EL")
MONITORS = {
    "NG": "the minimum vertical ground force in stance changes sign (the onset of a pulling ground)",
    "EN": "the leg's stretch at liftoff changes sign: the energy-neutral cycle (no liftoff loss)",
    "ET": "the base's vertical velocity at touchdown changes sign (touchdown and the apex change order)",
    "EL": "the base's vertical velocity at liftoff changes sign (liftoff and the lowest point change order)",
    "GR": "the foot's clearance at the apex (0: the foot grazes the ground)",
    "LC": "the minimum leg length above the collapse threshold (0: the leg collapses)",
}
"""Hybrid events a hopper branch monitors: a sign change of ``NG``, ``EN``, ``ET`` or ``EL`` is
located like the other special points; ``GR`` and ``LC`` cannot change sign on a branch (beyond them the map falls), so
they explain where a branch ends."""


class BranchProblem(Protocol):
    """``F(z, lam) = 0``: its residual, Jacobian ``[F_z | F_lam]`` and the multipliers of ``DP``."""

    size: int
    """Number of unknowns ``z``."""

    def residual(self, u: np.ndarray) -> np.ndarray | None: ...

    def jacobian(self, u: np.ndarray) -> np.ndarray | None: ...

    def multipliers(self, u: np.ndarray) -> np.ndarray | None: ...

    # optional: monitors(u) -> {name: value}, hybrid events whose sign changes are special points


@dataclass(frozen=True)
class BranchPoint:
    """One point of a branch: ``u = (z, lam)``, its multipliers (largest magnitude first), the
    test functions there, Newton iterations of its corrector and its residual ``max|F|``."""

    u: np.ndarray
    multipliers: np.ndarray
    tangent: np.ndarray
    tests: dict
    nit: int
    residual: float
    label: str = ""
    """"" for a regular point, or one of LABELS."""
    jacobian: np.ndarray | None = field(default=None, repr=False, compare=False)
    """``[F_z | F_lam]`` at ``u``: the corrector's chord matrix for the next point."""

    @property
    def parameter(self) -> float:
        return float(self.u[-1])

    @property
    def unstable(self) -> int:
        """Multipliers outside the unit circle."""
        return int(np.sum(np.abs(self.multipliers) > 1.0))


@dataclass
class Branch:
    """A continued branch, in the order computed (both directions: the backward part first,
    reversed, so that the points run along the branch)."""

    points: list[BranchPoint] = field(default_factory=list)
    message: str = ""

    @property
    def special(self) -> list[BranchPoint]:
        return [p for p in self.points if p.label and p.label != "EP"]


def _null_vector(J: np.ndarray, previous: np.ndarray | None, direction: float) -> np.ndarray:
    """Unit null vector of ``J`` (n, n+1), oriented along ``previous`` (or ``direction`` in lam)."""
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    if previous is not None:
        return t if t @ previous >= 0 else -t
    return t if t[-1] * direction >= 0 else -t


def _tests(J: np.ndarray, t: np.ndarray, mu: np.ndarray, monitors: dict) -> dict:
    pairs = mu[mu.imag > 1e-12]
    return monitors | {
        "LP": float(t[-1]),
        "BP": float(np.linalg.det(np.vstack((J, t)))),
        "PD": float(np.real(np.prod(mu + 1.0))),
        "SC": float(np.real(np.prod(mu - 1.0))),
        "NS": float(np.prod(np.abs(pairs) ** 2 - 1.0)) if len(pairs) else None,
        "pairs": len(pairs),
    }


def _crossed(a: dict, b: dict) -> list[str]:
    found = [k for k in ("LP", "BP", "PD", "NG", "EN", "ET", "EL") if k in a and k in b and a[k] * b[k] < 0]
    if a["SC"] * b["SC"] < 0 and "LP" not in found and "BP" not in found:
        found.append("SC")  # a multiplier through +1 that is no fold or branch point of F
    if a["pairs"] == b["pairs"] and a["NS"] is not None and a["NS"] * b["NS"] < 0:
        found.append("NS")
    return found


def continue_branch(
    problem: BranchProblem,
    u0: np.ndarray,
    *,
    direction: float = 1.0,
    ds: float = 0.05,
    ds_min: float = 1e-6,
    ds_max: float = 0.5,
    max_points: int = 100,
    bounds: tuple[float, float] = (-np.inf, np.inf),
    tol: float = 1e-10,
    max_corrector: int = 8,
    locate: bool = True,
    progress: Callable[[int, int], None] | None = None,
    along: np.ndarray | None = None,
) -> Branch:
    """Follow the branch through ``u0`` (a converged point) in the direction of increasing
    ``lam`` (``direction=1``) or decreasing (``-1``) for up to ``max_points`` points, while
    ``lam`` stays within ``bounds``. Special points are located to ``1e-8`` relative in ``lam``
    (``locate``) and inserted with their label; the last point is labelled ``EP`` with the reason
    in ``message``. ``along`` (a vector in ``u``) orients the first tangent instead of
    ``direction`` (a branch leaving a branch point)."""
    if not ds_min <= ds <= ds_max:
        raise InputError(f"ds: expected ds_min <= ds <= ds_max, got {ds_min:g}, {ds:g}, {ds_max:g}")
    u = np.asarray(u0, dtype=float)
    first = _point(problem, u, along, direction, 0, tol)
    if first is None:
        return Branch([], "the start point is not a fixed point (or its map fails)")
    branch = Branch([first])
    step = ds
    message = f"{max_points} points"
    withheld: list[str] = []
    while len(branch.points) < max_points:
        prev = branch.points[-1]
        new = _corrector(problem, prev, step, tol, max_corrector)
        if new is None:
            step /= 2
            if step < ds_min:
                message = f"the corrector failed down to ds = {ds_min:g} (a fall, a grazing event or the branch's end)"
                break
            continue
        if not bounds[0] <= new.parameter <= bounds[1]:
            message = f"the parameter left [{bounds[0]:g}, {bounds[1]:g}]"
            break
        found = []
        for label in _crossed(prev.tests, new.tests) if locate else []:
            why = _undecidable(label, prev, new)
            if why:
                withheld.append(
                    f"{label} between {prev.parameter:.6g} and {new.parameter:.6g} withheld ({why})"
                )
                continue
            located = _locate(problem, prev, step, label, tol, max_corrector)
            if located is not None:
                found.append(located)
        branch.points += sorted(found, key=lambda p: float((p.u - prev.u) @ prev.tangent))  # along the branch
        if prev.unstable != new.unstable and not _crossed(prev.tests, new.tests):
            new = _relabel(new, "SC")
        branch.points.append(new)
        if progress is not None:
            progress(len(branch.points), max_points)
        if new.nit <= 2 * CHORD_ITERATIONS:  # an easy correction: a longer step
            step = min(ds_max, step * 1.5)
        elif new.nit >= 4 * CHORD_ITERATIONS:
            step = max(ds_min, step * 0.5)
    last = branch.points[-1]
    branch.points[-1] = _relabel(last, "EP")
    near = [k for k in ("GR", "LC") if k in last.tests and last.tests[k] < 2e-3]
    if near and "corrector failed" in message:
        message += "; at the last point " + ", ".join(
            f"{k} = {last.tests[k]:.2e} ({MONITORS[k]})" for k in near
        )
    branch.message = "; ".join([message, *withheld])
    return branch


def _undecidable(label: str, a: BranchPoint, b: BranchPoint) -> str:
    """Why the crossing ``label`` between ``a`` and ``b`` cannot be decided ("" if it can): for
    PD and NS, when the multipliers' accuracy (the test ``EM``, the energy multiplier's distance
    from 1, where the problem reports one) is not below the crossing multiplier's distance from
    the unit circle at both ends."""
    if label not in ("PD", "NS") or "EM" not in a.tests or "EM" not in b.tests:
        return ""
    accuracy = max(a.tests["EM"], b.tests["EM"])

    def distance(p: BranchPoint) -> float:
        mu = p.multipliers
        if label == "PD":
            return float(np.min(np.abs(mu + 1.0)))
        pairs = mu[np.abs(mu.imag) > 1e-12]
        return float(np.min(np.abs(np.abs(pairs) - 1.0))) if len(pairs) else np.inf

    d = min(distance(a), distance(b))
    if accuracy < d:
        return ""
    return f"multipliers accurate to {accuracy:.1e} by the energy multiplier, the crossing one {d:.1e} from the unit circle"


def _relabel(p: BranchPoint, label: str) -> BranchPoint:
    return p if p.label and label == "EP" else replace(p, label=label)


def _point(problem, u, previous_tangent, direction, nit, tol, label="") -> BranchPoint | None:
    r = problem.residual(u)
    J = problem.jacobian(u)
    mu = problem.multipliers(u)
    if r is None or J is None or mu is None or not np.abs(r).max() < 100 * tol:
        return None
    t = _null_vector(J, previous_tangent, direction)
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    monitors = problem.monitors(u) if hasattr(problem, "monitors") else {}
    if hasattr(problem, "energy_multiplier"):
        e = problem.energy_multiplier(u)
        if e is not None:
            monitors = monitors | {"EM": float(abs(e - 1.0))}
    return BranchPoint(u.copy(), mu, t, _tests(J, t, mu, monitors), nit, float(np.abs(r).max()), label, J)


def _corrector(
    problem, prev: BranchPoint, s: float, tol: float, max_iter: int, label: str = ""
) -> BranchPoint | None:
    """The branch point at arclength ``s`` along ``prev``'s tangent (None if it fails).

    A chord method: the augmented matrix ``[[J], [t^T]]`` is factored once, from ``prev``'s
    Jacobian, and each iteration costs one residual; where the iterates contract slowly (ratio
    above CHORD_RATE) the Jacobian is recomputed at the iterate (a Newton step). The point must
    still reach ``|F| < tol``; only the work to get there changes."""
    t = prev.tangent
    target = prev.u + s * t
    w = target.copy()
    J = prev.jacobian if prev.jacobian is not None else problem.jacobian(prev.u)
    if J is None:
        return None
    try:
        lu = scipy.linalg.lu_factor(np.vstack((J, t)), check_finite=True)
    except (ValueError, np.linalg.LinAlgError):
        return None
    last, fresh, error = np.inf, False, np.inf
    for it in range(CHORD_ITERATIONS * max_iter + 1):
        r = problem.residual(w)
        if r is None:
            return None
        if np.abs(r).max() < tol and error < 1e-9:
            return _point(problem, w, t, 1.0, it, tol, label)
        G = np.append(r, t @ (w - target))
        dw = -scipy.linalg.lu_solve(lu, G)
        size = np.abs(dw).max()
        if not np.isfinite(size):
            return None
        w = w + dw
        # the error left after the step: the step itself after a Newton step, else the step
        # times rho / (1 - rho) for the observed contraction rho (linear convergence)
        rho = size / last if size > 0.0 else 0.0
        if size == 0.0 or fresh:
            error = size
        else:
            error = size * rho / (1.0 - rho) if 0.0 < rho < 1.0 else np.inf
        fresh = False
        if rho > CHORD_RATE:  # slow contraction: a fresh Jacobian at the iterate
            J = problem.jacobian(w)
            if J is None:
                return None
            try:
                lu = scipy.linalg.lu_factor(np.vstack((J, t)))
            except (ValueError, np.linalg.LinAlgError):
                return None
            last, fresh = np.inf, True
        else:
            last = size
    return None


def _locate(
    problem, prev: BranchPoint, ds: float, label: str, tol: float, max_iter: int
) -> BranchPoint | None:
    """The special point ``label`` between ``prev`` (s = 0) and s = ``ds``: the Illinois method
    on the test function, until the bracket spans less than ``1e-8`` relative in the parameter."""
    end = _corrector(problem, prev, ds, tol, max_iter)
    if end is None:
        return None
    (a, fa, pa), (b, fb, pb) = (0.0, prev.tests[label], prev), (ds, end.tests[label], end)
    for _ in range(60):
        s = b - fb * (b - a) / (fb - fa)
        p = _corrector(problem, prev, s, tol, max_iter, label)
        if p is None:
            return None
        f = p.tests[label]
        if f == 0.0:
            return p
        if f * fb < 0:
            a, fa, pa = b, fb, pb
        else:
            fa /= 2.0
        b, fb, pb = s, f, p
        if abs(pb.parameter - pa.parameter) <= 1e-8 * max(1.0, abs(pb.parameter)):
            return pb if abs(fb) <= abs(fa) else replace(pa, label=label)
    return pb


# ---------------------------------------------------------------- branch switching


def crossing_tangent(point: BranchPoint) -> np.ndarray:
    """At a branch point: the unit null vector of ``[F_z | F_lam]`` orthogonal to the branch's
    own tangent (the null space is two-dimensional there), the crossing branch's direction."""
    _, _, vt = np.linalg.svd(point.jacobian)
    null = vt[-2:]
    c = null @ point.tangent
    v = null.T @ np.array([-c[1], c[0]])
    return v / np.linalg.norm(v)


def doubling_tangent(point: BranchPoint) -> np.ndarray:
    """At a period doubling: ``(v, 0)`` with ``v`` the eigenvector of ``DP`` (on the unknowns)
    for the multiplier nearest -1, the direction of the period-2 branch from the period-1 point
    (a branch point of the doubled map)."""
    n = point.jacobian.shape[0]
    values, vectors = np.linalg.eig(point.jacobian[:, :n] + np.eye(n))
    v = np.real(vectors[:, int(np.argmin(np.abs(values + 1.0)))])
    return np.append(v, 0.0) / np.linalg.norm(v)


def switch_branch(
    problem: BranchProblem, point: BranchPoint, tangent: np.ndarray, *, ds: float = 0.05, tol: float = 1e-10,
    max_corrector: int = 8, both: bool = True, **options,
) -> Branch:  # fmt: skip
    """The branch through ``point`` (a BP of ``problem``, or a PD point with ``problem`` the
    doubled map) along ``tangent``: the first point is corrected on the hyperplane orthogonal to
    ``tangent`` at ``ds`` from ``point`` (a quarter of that, and so on down to ``ds_min``, where
    the map fails there or the corrector does not converge), then continued (``options`` as for
    :func:`continue_branch`); ``both`` also follows ``-tangent`` (the two halves of a crossing
    branch; the halves of a period-2 branch are the same orbit's two apexes, so PD needs one).
    ``point`` itself is on the returned branch, where the halves meet."""
    halves = []
    for sign in (1.0, -1.0) if both else (1.0,):
        t = sign * tangent / np.linalg.norm(tangent)
        first, trial = None, ds
        while first is None and trial >= options.get("ds_min", 1e-6):
            J = problem.jacobian(point.u + trial * t)  # the chord matrix off the (singular) branch point
            if J is not None:
                first = _corrector(problem, replace(point, tangent=t, jacobian=J), trial, tol, max_corrector)
            trial /= 4.0
        if first is None:
            halves.append(Branch([], f"no point along the new branch at ds = {ds:g} down to {4 * trial:g}"))
            continue
        step = min(max(4 * trial, options.get("ds_min", 1e-6)), ds)
        halves.append(
            continue_branch(
                problem, first.u, tol=tol, max_corrector=max_corrector, along=t, **{**options, "ds": step}
            )
        )
    if len(halves) == 1:
        return Branch([point, *halves[0].points], halves[0].message)
    down, up = halves[1], halves[0]
    points = list(reversed(down.points)) + [point] + up.points
    return Branch(points, f"along -t: {down.message}; along +t: {up.message}")


# ---------------------------------------------------------------- hoppers


class GaitBranch:
    """The apex map of a hopper as a branch problem in ``parameter`` (a registry name, or
    ``speed`` for the forward speed ``xdot``): ``z`` the free apex coordinates (all but ``xdot``),
    ``F = P(x)[z] - z``, the Jacobian and multipliers from the variational equations."""

    def __init__(self, hopper: Hopper, parameter: str, speed: float = 5.0, **map_options) -> None:
        if parameter != "speed":
            p = hopper.registry.get(parameter)
            if p is None or not p.numeric:
                numeric = [k for k, v in hopper.registry.items() if v.numeric]
                raise InputError(
                    f"--param {parameter}: expected a numeric parameter, one of {', '.join(numeric)}"
                )
        self.hopper, self.parameter, self.speed = hopper, parameter, float(speed)
        self.map = ApexMap(hopper, method="variational", **map_options)
        layout = hopper.layout
        self.k = layout.index("xdot")
        self.free = [i for i in range(layout.section_size) if i != self.k]
        self.size = len(self.free)
        self.steps = self.map.steps
        """Apex-to-apex steps per point of the branch (1; 2 on a :class:`DoubledGaitBranch`)."""
        self._last: tuple[bytes, object] | None = None
        self._eig: tuple[bytes, object] | None = None
        self._cycles: dict[bytes, object] = {}

    def apex(self, u: np.ndarray) -> np.ndarray:
        x = np.empty(self.size + 1)
        x[self.free] = u[:-1]
        x[self.k] = u[-1] if self.parameter == "speed" else self.speed
        return x

    def start(self, apex: np.ndarray) -> np.ndarray:
        """``u`` of an apex section state at the current parameter value."""
        lam = apex[self.k] if self.parameter == "speed" else self.hopper.value(self.parameter)
        return np.append(np.asarray(apex, dtype=float)[self.free], float(lam))

    def _values(self, u: np.ndarray) -> dict:
        return {} if self.parameter == "speed" else {self.parameter: float(u[-1])}

    def _jac(self, u: np.ndarray):
        key = u.tobytes()
        if self._last is None or self._last[0] != key:
            try:
                mono = self.map.jacobian(self.apex(u), self._values(u), (self.parameter,))
            except ValueError:  # a parameter value the model refuses
                mono = None
            self._last = (key, mono if mono is not None and mono.success else None)
        return self._last[1]

    def residual(self, u: np.ndarray) -> np.ndarray | None:
        try:
            value = self.map(self.apex(u), self._values(u)).apex
        except ValueError:
            return None
        return None if value is None else value[self.free] - u[:-1]

    def jacobian(self, u: np.ndarray) -> np.ndarray | None:
        mono = self._jac(u)
        if mono is None:
            return None
        Fz = mono.matrix[np.ix_(self.free, self.free)] - np.eye(self.size)
        return np.hstack((Fz, mono.parameter_jacobian[self.free]))

    def cycle(self, u: np.ndarray):
        """The :class:`~hopper_pin.gaits.analysis.CycleMeasures` of one recorded cycle at ``u`` (the
        map's ``steps`` steps; None if it falls), computed once per point (the monitors and the
        table share it)."""
        from hopper_pin.gaits.analysis import cycle_measures
        from hopper_pin.hybrid.simulation import simulate

        key = u.tobytes()
        if key not in self._cycles:
            if len(self._cycles) > 10_000:
                self._cycles.clear()
            dyn = self.map.dynamics(self._values(u))
            k = self.steps
            sim = simulate(dyn, self.apex(u), k, rtol=self.map.rtol, atol=self.map.atol, record=True)
            self._cycles[key] = cycle_measures(dyn, sim, k) if len(sim.steps) == k else None
        return self._cycles[key]

    def monitors(self, u: np.ndarray) -> dict:
        """MONITORS at ``u`` (m, N, m/s): the foot's height above the ground at the apex, and from
        one recorded cycle the minimum vertical ground force, the leg's margin to collapse, its
        stretch at liftoff and the base's vertical velocity at touchdown and liftoff."""
        dyn = self.map.dynamics(self._values(u))
        q = dyn.layout.full(self.apex(u))[: dyn.layout.nq]
        out = {"GR": float(dyn.foot_position(q)[1] - dyn.hopper.foot.radius)}
        m = self.cycle(u)
        if m is not None:
            out.update(
                NG=float(m.min_grf_z),
                LC=float(m.min_leg_length - collapsed_leg_length(dyn.hopper)),
                EN=float(m.liftoff_stretch),
                ET=float(m.touchdown_zdot),
                EL=float(m.liftoff_zdot),
            )
        return out

    def _eigen(self, u: np.ndarray):
        key = u.tobytes()
        if self._eig is None or self._eig[0] != key:
            mono = self._jac(u)
            eig = None
            if mono is not None:
                grad = energy_gradient(self.map.dynamics(self._values(u)), self.apex(u))
                eig = eigen_analysis(mono.matrix, mono.matrix, grad)
            self._eig = (key, eig)
        return self._eig[1]

    def level_jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """The Jacobian of one step on the energy level at ``u``: the map ``z -> P(z, xi)[z]``
        with ``xdot = xi(z)`` set so that the energy stays at its value at ``u``,
        ``DP[z, z] - DP[z, xdot] dE/dz / (dE/dxdot)``. For a map that conserves energy its
        eigenvalues are the multipliers without the energy one; for a lossy one they differ from
        them by about the loss (CHLS: 1e-4)."""
        mono = self._jac(u)
        if mono is None:
            return None
        return self._on_level(mono.matrix, energy_gradient(self.map.dynamics(self._values(u)), self.apex(u)))

    def _on_level(self, DP: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """``DP`` of one step on the energy level whose gradient at the step's start is ``grad``."""
        f, k = self.free, self.k
        return DP[np.ix_(f, f)] - np.outer(DP[f, k], grad[f] / grad[k])

    def multipliers(self, u: np.ndarray) -> np.ndarray | None:
        """The multipliers of ``DP`` without the energy one (the eigenvalue whose left
        eigenvector is the energy gradient's direction, ~1; ``analysis.eigen_analysis``)."""
        eig = self._eigen(u)
        return None if eig is None else np.delete(eig.values, eig.energy_index)

    def energy_multiplier(self, u: np.ndarray) -> complex | None:
        """The energy multiplier: exactly 1 for a map that conserves energy to first order (a
        passive cycle), so its distance from 1 bounds the multipliers' error there (for a lossy
        cycle it also holds the loss, and the bound is conservative)."""
        eig = self._eigen(u)
        return None if eig is None else complex(eig.values[eig.energy_index])


class DoubledGaitBranch(GaitBranch):
    """The period-2 problem of a :class:`GaitBranch`: two steps of the apex map, with the
    energy restored at the middle apex (``xdot`` set so that the energy is the first apex's).

    The period-1 branch holds ``xdot`` and drops its equation, so a lossy cycle's speed comes
    back off by its mismatch, which a second plain step amplifies: the plain two-step map does
    not have the period-1 points as fixed points, and nothing branches off at a period
    doubling. With the energy restored it does: every period-1 point is a fixed point, the
    multipliers are those of two steps on the energy level (:meth:`level_jacobian`; the gait's
    without the energy one, to the loss), and at a PD the period-2 branch crosses. Its points
    come back after two steps up to the energy restored at the middle apex; the table's
    measures (speed mismatch, losses) come from the two steps simulated without it."""

    def __init__(self, hopper: Hopper, parameter: str, speed: float = 5.0, **map_options) -> None:
        super().__init__(hopper, parameter, speed, **{**map_options, "steps": 1})
        self.steps = 2
        self._pair: tuple[bytes, object] | None = None
        self._pair_jac: tuple[bytes, object] | None = None

    def _restore(self, dyn, x: np.ndarray, target: float) -> np.ndarray | None:
        """``x`` with ``xdot`` moved to the nearer root of ``E(x) = target`` (the energy is
        quadratic in ``xdot``); None if no ``xdot`` reaches ``target``."""

        def e(dx: float) -> float:
            y = x.copy()
            y[self.k] += dx
            return apex_energy(dyn, y)

        e0, ep, em = e(0.0), e(1.0), e(-1.0)
        a, b, c = (ep + em - 2.0 * e0) / 2.0, (ep - em) / 2.0, e0 - target
        disc = b * b - 4.0 * a * c
        if not (disc >= 0.0 and a > 0.0):
            return None
        root = np.sqrt(disc)
        y = x.copy()
        y[self.k] += -2.0 * c / (b + root if b >= 0.0 else b - root)
        return y

    def _two(self, u: np.ndarray):
        """``(x0, x1, x1 restored, x2)`` at ``u``, or None where a step fails."""
        key = u.tobytes()
        if self._pair is None or self._pair[0] != key:
            x0, pair = self.apex(u), None
            try:
                dyn = self.map.dynamics(self._values(u))
                x1 = self.map(x0, self._values(u)).apex
                x1r = None if x1 is None else self._restore(dyn, x1, apex_energy(dyn, x0))
                x2 = None if x1r is None else self.map(x1r, self._values(u)).apex
                pair = None if x2 is None else (x0, x1, x1r, x2)
            except ValueError:  # a parameter value the model refuses
                pass
            self._pair = (key, pair)
        return self._pair[1]

    def residual(self, u: np.ndarray) -> np.ndarray | None:
        two = self._two(u)
        return None if two is None else two[3][self.free] - two[0][self.free]

    def _energy_slope(self, u: np.ndarray, x: np.ndarray) -> float:
        """``dE/dp`` (J per unit) at the apex state ``x`` for the registry parameter, by central
        differences (0 for the speed)."""
        if self.parameter == "speed":
            return 0.0
        p = float(u[-1])
        h = 1e-6 * max(1.0, abs(p))
        up, down = (apex_energy(self.map.dynamics({self.parameter: p + s}), x) for s in (h, -h))
        return (up - down) / (2.0 * h)

    def _pieces(self, u: np.ndarray):
        """Per step: ``DP``, ``dP/dp`` (zeros for the speed) and the energy gradient at its
        start, and ``dE/dp`` there; None where a step fails."""
        key = u.tobytes()
        if self._pair_jac is None or self._pair_jac[0] != key:
            two, pieces = self._two(u), None
            wrt = () if self.parameter == "speed" else (self.parameter,)
            if two is not None:
                dyn = self.map.dynamics(self._values(u))
                pieces = []
                for x in (two[0], two[2]):
                    mono = self.map.jacobian(x, self._values(u), wrt)
                    if mono is None or not mono.success:
                        pieces = None
                        break
                    dp = mono.parameter_jacobian[:, 0] if wrt else np.zeros(len(x))
                    pieces.append((mono.matrix, dp, energy_gradient(dyn, x), self._energy_slope(u, x)))
            self._pair_jac = (key, pieces)
        return self._pair_jac[1]

    def jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """``[F_z | F_lam]`` by the chain rule through both steps and the restoration of the
        energy (whose ``xdot`` follows from the implicit function theorem)."""
        pieces = self._pieces(u)
        if pieces is None:
            return None
        (DP0, dp0, g0, e0), (DP1, dp1, g1, e1) = pieces
        n, m, f, k = len(g0), self.size, self.free, self.k
        X0 = np.zeros((n, m + 1))
        X0[f, np.arange(m)] = 1.0
        if self.parameter == "speed":
            X0[k, m] = 1.0
        lam = np.zeros(m + 1)
        lam[m] = 1.0
        E0 = g0 @ X0 + e0 * lam
        X1 = DP0 @ X0 + np.outer(dp0, lam)
        X1[k] = (E0 - g1[f] @ X1[f] - e1 * lam) / g1[k]
        X2 = DP1 @ X1 + np.outer(dp1, lam)
        return X2[f] - X0[f]

    def level_jacobian(self, u: np.ndarray) -> np.ndarray | None:
        """The two steps on the energy level: the product of each step's."""
        pieces = self._pieces(u)
        if pieces is None:
            return None
        (DP0, _, g0, _), (DP1, _, g1, _) = pieces
        return self._on_level(DP1, g1) @ self._on_level(DP0, g0)

    def multipliers(self, u: np.ndarray) -> np.ndarray | None:
        """The eigenvalues of :meth:`level_jacobian`: the period-2 orbit's multipliers."""
        L = self.level_jacobian(u)
        return None if L is None else np.linalg.eigvals(L)

    def energy_multiplier(self, u: np.ndarray) -> complex | None:
        """None: the energy is restored, so no multiplier measures the others' accuracy."""
        return None


def switch_gait_branch(
    hopper: Hopper, parameter: str, speed: float, u: np.ndarray, label: str, *, tol: float = 1e-10,
    map_options: dict | None = None, **options,
) -> tuple[GaitBranch, Branch]:  # fmt: skip
    """The branch leaving the special point ``u`` of a hopper branch in ``parameter``: at a
    ``BP`` the crossing branch (both halves), at a ``PD`` the period-2 branch (a
    :class:`DoubledGaitBranch`, on which the PD point is a branch point: the new branch leaves
    along its Jacobian's second null vector, :func:`crossing_tangent`). Returns the problem the
    new branch solves and the branch; ``options`` go to :func:`switch_branch`."""
    if label not in ("BP", "PD"):
        raise InputError(f"branch switching: expected a BP or PD point, got {label or 'a regular point'}")
    map_options = map_options or {}
    problem = GaitBranch(hopper, parameter, speed, **map_options)
    point = _point(problem, np.asarray(u, dtype=float), None, 1.0, 0, tol)
    if point is None:
        raise InputError(f"branch switching: the {label} point is not a fixed point (or its map fails)")
    if label == "BP":
        return problem, switch_branch(problem, point, crossing_tangent(point), tol=tol, **options)
    doubled = DoubledGaitBranch(hopper, parameter, speed, **map_options)
    start = _point(doubled, point.u, None, 1.0, 0, tol)
    if start is None:
        r = doubled.residual(point.u)
        raise InputError(
            "branch switching: the PD point is not a fixed point of the two-step map on its energy level "
            f"(max|F| = {np.abs(r).max() if r is not None else float('inf'):.2g}, above {100 * tol:g})"
        )
    return doubled, switch_branch(doubled, start, crossing_tangent(start), tol=tol, both=False, **options)


def both_ways(problem: BranchProblem, u0: np.ndarray, **options) -> Branch:
    """The branch through ``u0`` continued in both directions, ordered by increasing ``lam`` at
    the start (the backward part reversed, the start point once)."""
    down = continue_branch(problem, u0, direction=-1.0, **options)
    up = continue_branch(problem, u0, direction=1.0, **options)
    points = list(reversed(down.points[1:])) + up.points
    if down.points:
        points[0] = _relabel(points[0], "EP")
    message = f"decreasing: {down.message}; increasing: {up.message}"
    return Branch(points, message)


def branch_rows(problem: GaitBranch, branch: Branch) -> list[dict]:
    """A tidy table of a hopper branch, one row per point: the parameter, the apex state by name,
    the multipliers (magnitude, real and imaginary parts; the energy one left out), the number
    outside the unit circle, the cycle's period, stance time, energy change and minimum vertical
    ground force with the time it is negative and the impact and liftoff losses (one recorded
    cycle), the speed mismatch and the passive-cycle verdict (as in
    ``find_gait``), the foot's clearance at the apex and the leg's margin to collapse (m), the
    label, Newton iterations and the residual."""
    from hopper_pin.settings import DEFAULT_MAX_SPEED_MISMATCH

    layout = problem.hopper.layout
    rows = []
    for p in branch.points:
        x = problem.apex(p.u)
        m = problem.cycle(p.u)
        row = {
            "parameter": problem.parameter,
            "value": p.parameter,
            "label": p.label,
            "steps": problem.steps,
        }
        row.update({name: float(v) for name, v in zip(layout.section_names, x)})
        for i, mu in enumerate(p.multipliers):
            row[f"mu{i}_abs"], row[f"mu{i}_re"], row[f"mu{i}_im"] = (
                float(abs(mu)),
                float(mu.real),
                float(mu.imag),
            )
        row.update(
            unstable=p.unstable,
            stable=p.unstable == 0,
            period=m.period if m else float("nan"),
            stance_time=m.stance_time if m else float("nan"),
            energy_change=m.energy_change if m else float("nan"),
            speed_mismatch=m.speed_mismatch if m else float("nan"),
            passive=bool(m is not None and abs(m.speed_mismatch) <= DEFAULT_MAX_SPEED_MISMATCH),
            min_grf_z=m.min_grf_z if m else float("nan"),
            negative_grf_time=m.negative_grf_time if m else float("nan"),
            impact_loss=m.impact_loss if m else float("nan"),
            liftoff_loss=m.liftoff_loss if m else float("nan"),
            liftoff_stretch=m.liftoff_stretch if m else float("nan"),
            touchdown_slip=m.touchdown_slip if m else float("nan"),
            energy_multiplier_error=p.tests.get("EM", float("nan")),
            apex_clearance=p.tests.get("GR", float("nan")),
            collapse_margin=p.tests.get("LC", float("nan")),
            nit=p.nit,
            residual=p.residual,
        )
        rows.append(row)
    return rows

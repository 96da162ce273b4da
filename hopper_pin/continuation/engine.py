"""Pseudo-arclength continuation of fixed points in one parameter, with special points located.

The problem is ``F(z, lam) = 0`` with ``z`` (n,) the unknowns and ``lam`` the parameter; ``u =
(z, lam)``. From a converged point the tangent ``t`` (a unit null vector of ``[F_z | F_lam]``,
oriented along the branch) predicts ``u + ds t``; the corrector is a chord method on
``[F(w); t . (w - u - ds t)] = 0``. The step grows after easy corrections and halves after
failed ones, within ``[ds_min, ds_max]``.

Special points (AUTO's labels) are detected by a sign change of a test function between two
consecutive points and located by the Illinois method on the arclength, each corrector solve a
point of the branch (where the corrector fails near the point, at a branch point whose augmented
Jacobian is singular, the bracket is narrowed by bisection as far as it converges, and the
branch's message says how far off the point may be): ``LP`` (fold: the ``lam`` component of the tangent), ``BP`` (branch point:
the determinant of the augmented Jacobian ``[[F_z, F_lam], [t^T]]``), ``PD`` (period doubling:
``det(DP + I)``, a multiplier through -1), ``NS`` (Neimark-Sacker: ``prod(|mu|^2 - 1)`` over the
complex pairs, compared only between points with as many pairs), ``SC`` (stability change:
``det(DP - I)``, a multiplier through +1 where neither LP nor BP explains it: for a hopper the
multipliers are those of the whole section map, whose ``xdot`` the branch's ``F`` holds fixed).
A change in the number of multipliers outside the unit circle that none of those explains is
labelled ``SC`` too, at the first point after it (not located).

The interface is small so that maps with known answers test it: a :class:`BranchProblem` gives
``residual(u)``, ``jacobian(u) -> (n, n+1)`` and ``multipliers(u)`` (or None when the map fails).
This module knows nothing of hoppers; :mod:`hopper_pin.continuation.gait_branches` holds the
gait problems built on it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
import scipy.linalg

from hopper_pin.errors import InputError

CHORD_RATE = 0.5
"""The corrector recomputes the Jacobian when a chord step shrinks by less than this factor."""
STEP_TOLERANCE = 1e-9
"""The corrector's bound on the error left in the unknowns (their units); a problem whose Jacobian
is of central differences may set a looser ``step_tolerance`` of its own."""
CHORD_ITERATIONS = 3
"""Chord iterations allowed per Newton iteration of ``max_corrector``."""
JUMP = 1e-3
"""A located special point's test function jumps across zero (the tangent turning over at a
branch point) where the bracket's ends keep more than this of its size at the step's ends."""
APPROACHES = 6
"""Where a special point's corrector fails at a trial, how many points towards each end are tried."""
LABELS = ("EP", "LP", "BP", "PD", "NS", "SC", "NG", "EN", "ET", "EL", "FS")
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
    first = evaluate_point(problem, u, along, direction, 0, tol)
    if first is None:
        return Branch([], "the start point is not a fixed point (or its map fails)")
    branch = Branch([first])
    step = ds
    message = f"{max_points} points"
    withheld: list[str] = []
    while len(branch.points) < max_points:
        prev = branch.points[-1]
        new = corrector(problem, prev, step, tol, max_corrector)
        if new is None:
            step /= 2
            if step < ds_min:
                message = f"the corrector failed down to ds = {ds_min:g} (a fall, a grazing event or the branch's end)"
                break
            continue
        if not bounds[0] <= new.parameter <= bounds[1]:
            message = f"the parameter left [{bounds[0]:g}, {bounds[1]:g}]"
            break
        found = _special_points(problem, prev, new, step, tol, max_corrector, withheld) if locate else []
        for same in [
            f for f in found if np.array_equal(f.u, prev.u) or np.allclose(f.u, new.u, rtol=1e-12, atol=0)
        ]:
            found.remove(same)  # a bracket's end: the point itself, labelled
            if np.array_equal(same.u, prev.u):
                branch.points[-1] = _relabel(prev, same.label)
            else:
                new = _relabel(new, same.label)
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


def _special_points(problem, prev: BranchPoint, new: BranchPoint, step: float, tol: float, max_corrector: int,
                    withheld: list[str]) -> list[BranchPoint]:  # fmt: skip
    """The special points whose tests change sign from ``prev`` to ``new`` (``step`` on), located;
    what is undecidable, not located or located roughly, said in ``withheld``."""
    found = []
    for label in _crossed(prev.tests, new.tests):
        why = _undecidable(label, prev, new)
        if why:
            withheld.append(f"{label} between {prev.parameter:.6g} and {new.parameter:.6g} withheld ({why})")
            continue
        located, within = _locate(problem, prev, step, label, tol, max_corrector)
        if located is None:
            withheld.append(
                f"{label} between {prev.parameter:.6g} and {new.parameter:.6g} not located (its corrector failed)"
            )
            continue
        found.append(located)
        if within is not None:
            digits = max(3, int(np.ceil(np.log10(max(abs(located.parameter), 1e-300) / within))) + 1)
            withheld.append(
                f"{label} at {located.parameter:.{digits}g} located to about +-{within:.2g} (near it the "
                "corrector fails or the test function jumps across zero, the branch's Jacobian singular; the "
                f"point's test value {located.tests[label]:.2g} is that far from zero at its slope around)"
            )
    return found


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


def evaluate_point(
    problem: BranchProblem,
    u: np.ndarray,
    previous_tangent: np.ndarray | None,
    direction: float,
    nit: int,
    tol: float,
    label: str = "",
) -> BranchPoint | None:
    """The point of a branch at ``u``, if ``u`` is a fixed point of ``problem``.

    Parameters
    ----------
    problem : BranchProblem
        The problem ``F(z, lam) = 0``; its optional ``monitors(u)`` and ``energy_multiplier(u)``
        add to the point's test functions.
    u : numpy.ndarray, shape (n + 1,)
        ``(z, lam)``, in the units of the problem's unknowns and parameter (for a hopper the free
        apex coordinates, in m, rad, m/s and rad/s, then the parameter in its registry unit, or
        m/s for ``speed``).
    previous_tangent : numpy.ndarray or None
        A vector in ``u`` (same units) that orients the tangent; None orients it by ``direction``.
    direction : float
        Sign of the tangent's ``lam`` component where ``previous_tangent`` is None (+1: increasing
        ``lam``, -1: decreasing; dimensionless).
    nit : int
        Newton iterations spent on the point by its corrector (recorded on it).
    tol : float
        Residual tolerance, in the units of ``F`` (those of ``z``): ``u`` is accepted when
        ``max|F(u)| < 100 tol``.
    label : str, optional
        "" for a regular point, or one of LABELS.

    Returns
    -------
    BranchPoint or None
        The point with its unit tangent, its multipliers (largest magnitude first), its test
        functions and ``[F_z | F_lam]`` at ``u`` (the next corrector's chord matrix); None where
        the residual, the Jacobian or the multipliers fail or ``max|F(u)|`` is not below
        ``100 tol``.
    """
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


def corrector(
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
        if np.abs(r).max() < tol and error < getattr(problem, "step_tolerance", STEP_TOLERANCE):
            return evaluate_point(problem, w, t, 1.0, it, tol, label)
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
) -> tuple[BranchPoint | None, float | None]:
    """The special point ``label`` between ``prev`` (s = 0) and s = ``ds``: the Illinois method
    on the test function, until the bracket spans less than ``1e-8`` relative in the parameter.
    Where the corrector fails at a trial (near a branch point, whose augmented Jacobian is
    singular), points halfway towards either end of the bracket are tried instead (at most
    :data:`APPROACHES` towards each); where they fail too, the bracket's end
    nearer the root is the point. Returned with how far from the root its test value puts it at
    the test function's slope between ``prev`` and the far end where the corrector failed or the
    test function jumps (:func:`_off`; None at a root). None (and None) where the far end does
    not converge."""
    end = corrector(problem, prev, ds, tol, max_iter)
    if end is None:
        return None, None
    (a, fa, pa), (b, fb, pb) = (0.0, prev.tests[label], prev), (ds, end.tests[label], end)
    slope = abs((fb - fa) / (pb.parameter - pa.parameter)) if pb.parameter != pa.parameter else 0.0
    for _ in range(60):
        s = b - fb * (b - a) / (fb - fa)
        p = corrector(problem, prev, s, tol, max_iter, label)
        trial = s
        for end_s in (a, b) if p is None else ():  # halfway towards each end in turn, the root's far side too
            for _ in range(APPROACHES):
                s = 0.5 * (s + end_s)
                p = corrector(problem, prev, s, tol, max_iter, label)
                if p is not None:
                    break
            if p is not None:
                break
            s = trial
        if p is None:
            near = replace(pb if abs(fb) <= abs(fa) else pa, label=label)
            return near, _off(near, label, slope) or abs(pb.parameter - pa.parameter)
        f = p.tests[label]
        if f == 0.0:
            return p, None
        if f * fb < 0:
            a, fa, pa = b, fb, pb
        else:
            fa /= 2.0
        b, fb, pb = s, f, p
        if abs(pb.parameter - pa.parameter) <= 1e-8 * max(1.0, abs(pb.parameter)):
            break
    near = pb if abs(pb.tests[label]) <= abs(pa.tests[label]) else replace(pa, label=label)
    scale = max(abs(prev.tests[label]), abs(end.tests[label]))
    jumps = min(abs(pa.tests[label]), abs(pb.tests[label])) > JUMP * scale
    return near, _off(near, label, slope) if jumps else None


def _off(point: BranchPoint, label: str, slope: float) -> float | None:
    """How far (in the parameter) ``point``'s test value puts it from the root at ``slope``
    (None without a slope)."""
    return abs(point.tests[label]) / slope if slope > 0 else None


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

"""Branch switching: the crossing branch at a branch point (BP) and the period-2 branch at a
period doubling (PD), each started off the point along its direction and then continued
(:func:`~hopper_pin.continuation.engine.continue_branch`). ``tol`` bounds the corrector's
residual ``max|F|``, in the unknowns' own units."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hopper_pin.continuation.engine import Branch, BranchPoint, BranchProblem, continue_branch, corrector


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
                first = corrector(problem, replace(point, tangent=t, jacobian=J), trial, tol, max_corrector)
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

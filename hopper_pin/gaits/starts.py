"""Initial guesses for the gait search: a coarse scan of symmetric apex states.

The scan evaluates the return map on a grid of apex states with every angle at its rest value
(``theta = phi = 0`` for the paper's models) over the height ``z``, ``thetadot`` and the hip's
rate (``phidot``), ``xdot`` fixed at the speed, and ranks the points by the residual
``max|P(x) - x|`` on the free coordinates. The scan is serial and silent unless it is given an
``executor`` (anything with the :class:`concurrent.futures.Executor` interface: a process pool,
a Dask client's executor) and a ``progress`` callback ``progress(done, total)``.
Heights and clearances in m, rates in rad/s or m/s.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from functools import partial

import numpy as np

from hopper_pin.gaits.solver import GaitProblem
from hopper_pin.model.hopper import Hopper


@dataclass(frozen=True)
class ScanGrid:
    """Grid of the scan: apex height above the standing height, and the two angular rates."""

    clearance: tuple[float, float, int] = (0.02, 0.8, 9)
    """Apex height above the standing height (the foot touching with every joint at rest;
    ``d + l0 + r`` for the paper's models), m: start, stop, count."""
    thetadot: tuple[float, float, int] = (-3.0, 0.0, 7)
    phidot: tuple[float, float, int] = (2.0, 14.0, 7)
    """The hip's rate (the first joint below the trunk), rad/s or m/s."""

    def points(self, hopper: Hopper) -> np.ndarray:
        """Grid points (N, section size), other coordinates at rest (the scan sets the fixed ones)."""
        layout = hopper.layout
        rest = layout.full(np.zeros(layout.section_size))
        rest[: layout.nq] = hopper.rest_configuration
        section_rest = layout.section(rest)
        zs = hopper.standing_height + np.linspace(*self.clearance)
        grid = np.array(
            np.meshgrid(zs, np.linspace(*self.thetadot), np.linspace(*self.phidot), indexing="ij")
        )
        z, td, pd = (g.ravel() for g in grid)
        pts = np.tile(section_rest, (len(z), 1))
        pts[:, layout.index("z")] = z
        pts[:, layout.index("thetadot")] = td
        pts[:, layout.index(layout.q_names[3] + "dot")] = pd
        return pts


def _residual_norms(spec, problem_kwargs: dict, apexes: np.ndarray) -> list[float]:
    """Residual norms for a chunk of apex states (a process builds its own model once per chunk)."""
    problem = GaitProblem(spec.load(), **problem_kwargs)
    xs = [problem.apex(problem.unknowns(apex)) for apex in apexes]
    values = problem.map.batch(np.array(xs))
    return [
        float(np.abs(problem.equations(x, v)).max()) if np.isfinite(v).all() else float("inf")
        for x, v in zip(xs, values)
    ]


Progress = Callable[[int, int], None]
"""``progress(done, total)``: called as work completes (points, evaluations, ...)."""


def scan(
    problem: GaitProblem,
    grid: ScanGrid,
    executor: Executor | None = None,
    progress: Progress | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Residual norms at every grid point: returns ``(points (N, section size), norms (N,))`` best
    first (a point that falls has norm ``inf``). Chunks of 8 points go to ``executor`` when one
    is given, each rebuilt there from the hopper's :class:`~hopper_pin.model.hopper.HopperSpec` with the
    problem's dynamics backend; the result does not depend on the executor."""
    pts = grid.points(problem.hopper)
    for name, value in problem.fixed:
        pts[:, problem.hopper.layout.index(name)] = value
    kwargs = {
        "fixed": problem.fixed,
        "free_parameters": (),
        "rtol": problem.rtol,
        "atol": problem.atol,
        "backend": problem.backend,
        "steps": problem.steps,
    }
    norms = np.array(
        chunked(partial(_residual_norms, problem.hopper.spec, kwargs), pts, 8, executor, progress)
    )
    order = np.argsort(norms, kind="stable")
    return pts[order], norms[order]


def chunked(work: Callable[[np.ndarray], list], points: np.ndarray, size: int, executor: Executor | None = None,
            progress: Progress | None = None) -> list:  # fmt: skip
    """``work(chunk)`` (a list, one entry per row) over the rows of ``points`` in chunks of about
    ``size``, on ``executor`` where one is given, in order; ``progress(done, total)`` after each
    chunk. The entries of every chunk, concatenated."""
    chunks = np.array_split(points, max(1, len(points) // size))
    parts = map(work, chunks) if executor is None else executor.map(work, chunks)
    out: list = []
    for part in parts:
        out.extend(part)
        if progress is not None:
            progress(len(out), len(points))
    return out

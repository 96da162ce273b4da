"""Initial guesses for the gait search: a coarse scan of symmetric apex states.

The scan evaluates the return map on a grid of apex states with ``theta = phi = 0`` over
``z``, ``thetadot`` and ``phidot`` (``xdot`` fixed at the speed) and ranks the points by the
residual ``max|P(x) - x|`` on the free coordinates. Points run on several processes when
``workers > 1``; a progress bar goes to stderr on a terminal.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial

import numpy as np
from tqdm import tqdm

from .model import Hopper, _build
from .search import GaitProblem
from .state import reduced_index


@dataclass(frozen=True)
class ScanGrid:
    """Grid of the scan: apex height above the standing height, and the two angular rates."""

    clearance: tuple[float, float, int] = (0.02, 0.8, 9)
    """Apex height above ``d + l0 + r`` (m): start, stop, count."""
    thetadot: tuple[float, float, int] = (-3.0, 0.0, 7)
    phidot: tuple[float, float, int] = (2.0, 14.0, 7)

    def points(self, hopper: Hopper) -> np.ndarray:
        """Grid points (N, 6) with ``theta = phi = xdot = 0`` (the scan sets the fixed ones)."""
        p = hopper.params
        zs = p.d + p.leg_rest + p.foot_radius + np.linspace(*self.clearance)
        grid = np.array(
            np.meshgrid(zs, np.linspace(*self.thetadot), np.linspace(*self.phidot), indexing="ij")
        )
        z, td, pd = (g.ravel() for g in grid)
        zero = np.zeros_like(z)
        return np.column_stack((z, zero, zero, zero, td, pd))


def _residual_norms(spec: tuple, problem_kwargs: dict, apexes: np.ndarray) -> list[float]:
    """Residual norms for a chunk of apex states (a process builds its own model once per chunk)."""
    problem = GaitProblem(_build(*spec), **problem_kwargs)
    out = []
    for apex in apexes:
        r = problem.residual(problem.unknowns(apex))
        out.append(float("inf") if r is None else float(np.abs(r).max()))
    return out


def scan(
    problem: GaitProblem, grid: ScanGrid, workers: int | None = None, progress: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Residual norms at every grid point: returns ``(points (N, 6), norms (N,))`` best first."""
    pts = grid.points(problem.hopper)
    for name, value in problem.fixed:
        pts[:, reduced_index(name)] = value
    h = problem.hopper
    spec = (h.urdf, h.source, h.name, dict(h.overrides))
    kwargs = {"fixed": problem.fixed, "free_parameters": (), "rtol": problem.rtol, "atol": problem.atol}
    workers = min(os.cpu_count() or 1, 2) if workers is None else workers
    chunks = np.array_split(pts, max(1, len(pts) // 8))
    norms: list[float] = []
    with tqdm(total=len(pts), desc="scan", disable=(not progress) or None, leave=False) as bar:
        if workers > 1:
            with ProcessPoolExecutor(workers) as pool:
                for part in pool.map(partial(_residual_norms, spec, kwargs), chunks):
                    norms.extend(part)
                    bar.update(len(part))
        else:
            for chunk in chunks:
                norms.extend(_residual_norms(spec, kwargs, chunk))
                bar.update(len(chunk))
    norms = np.array(norms)
    order = np.argsort(norms, kind="stable")
    return pts[order], norms[order]

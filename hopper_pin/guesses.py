"""Initial guesses for the gait search: a coarse scan of symmetric apex states.

The scan evaluates the return map on a grid of apex states with every angle at its rest value
(``theta = phi = 0`` for the paper's models) over the height ``z``, ``thetadot`` and the hip's
rate (``phidot``), ``xdot`` fixed at the speed, and ranks the points by the residual
``max|P(x) - x|`` on the free coordinates. Points run on several processes when
``workers > 1``; a progress bar goes to stderr on a terminal.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import partial

import numpy as np
from tqdm import tqdm

from .model import Hopper
from .search import GaitProblem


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
    out = []
    for apex in apexes:
        r = problem.residual(problem.unknowns(apex))
        out.append(float("inf") if r is None else float(np.abs(r).max()))
    return out


def scan(
    problem: GaitProblem, grid: ScanGrid, workers: int | None = None, progress: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Residual norms at every grid point: returns ``(points (N, section size), norms (N,))`` best first."""
    pts = grid.points(problem.hopper)
    for name, value in problem.fixed:
        pts[:, problem.hopper.layout.index(name)] = value
    spec = problem.hopper.spec
    kwargs = {
        "fixed": problem.fixed,
        "free_parameters": (),
        "rtol": problem.rtol,
        "atol": problem.atol,
        "backend": problem.backend,
    }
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

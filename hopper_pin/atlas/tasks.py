"""A hopper's atlas: every fixed point of the apex map over a grid of two or three parameters.

A hopper's slice (``slices.py`` has the algorithm) is the branch problem of its apex map in the
first axis (``speed`` or a registry parameter, :class:`~hopper_pin.continuation.GaitBranch`), its
search at a grid value is ``find_gait`` (the model's stored guess, then a scan) and its special
points are those of its branches (LP, PD, NS, BP, SC, NG, EP). A task carries a
:class:`~hopper_pin.model.hopper.HopperSpec` and plain settings, never a built model. The store's
fingerprint (:func:`fingerprint`) is any atlas's, a hopper's or a body's.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.atlas.body_tasks import BodyAtlasSpec
from hopper_pin.atlas.grid import MAX_AXES, MAX_AXIS_POINTS, MAX_GRID_POINTS, AtlasGrid, AtlasSettings, Axis
from hopper_pin.atlas.slices import Progress, SliceTask, cycles_in, run, solve_slice
from hopper_pin.continuation import Branch, BranchPoint, GaitBranch, branch_rows
from hopper_pin.engine.compiled import backend as dynamics_class
from hopper_pin.gaits.find import find_gait
from hopper_pin.gaits.starts import ScanGrid
from hopper_pin.model.hopper import Hopper, HopperSpec
from hopper_pin.model.varied import SPEED, SPEED_UNIT, Varied, split
from hopper_pin.settings import DEFAULT_SPEED, SCAN_GRIDS, NewtonOptions, Tolerances

__all__ = [
    "MAX_AXES",
    "MAX_AXIS_POINTS",
    "MAX_GRID_POINTS",
    "SCANS",
    "AtlasGrid",
    "AtlasSettings",
    "AtlasTask",
    "Axis",
    "HopperSlice",
    "Progress",
    "atlas_meta",
    "cycles_in",
    "fingerprint",
    "run",
    "solve_slice",
]

SCANS = dict(zip(SCAN_GRIDS, (ScanGrid(), ScanGrid((0.02, 0.8, 5), (-3.0, 0.0, 4), (2.0, 14.0, 4)))))
"""Scan grids of the gait search where no branch reached: 441 or 80 return maps."""


@dataclass(frozen=True)
class AtlasTask(SliceTask):
    """One slice of a hopper's atlas: the robot, the grid, the settings and the task's index."""

    spec: HopperSpec
    grid: AtlasGrid
    settings: AtlasSettings
    index: int

    def slice_problem(self) -> HopperSlice:
        """The slice's hopper (the other axes' values set) and its branch problem in the first axis."""
        s, name = self.settings, self.grid.axes[0].name
        hopper = self.spec.load()
        params, speed = split(self.grid.others(self.index), DEFAULT_SPEED)
        if params:
            hopper = hopper.with_parameters(params)
        problem = GaitBranch(hopper, name, speed, rtol=s.rtol, atol=s.atol, backend=dynamics_class(s.backend))
        home = Varied(name).value(hopper, hopper.guess, speed)
        return HopperSlice(hopper, name, speed, problem, home, s)


@dataclass(frozen=True)
class HopperSlice:
    """A hopper's :class:`~hopper_pin.atlas.slices.SliceProblem`: its branch problem in the first
    axis ``name`` at the forward speed ``speed`` (m/s; unless ``name`` is the speed), and its own
    value of that axis ``home`` (the stored guess's)."""

    hopper: Hopper
    name: str
    speed: float
    problem: GaitBranch
    home: float
    settings: AtlasSettings

    def search(self, value: float, nearby: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The fixed points ``find_gait`` finds at ``name = value`` (passive or not; its stored
        guess, then the scan: ``nearby`` is not needed)."""
        s = self.settings
        hopper, speed = Varied(self.name).at(self.hopper, value, self.speed)
        result = find_gait(
            hopper, speed, solver=NewtonOptions(tol=s.tol, max_iter=s.max_iter), tolerances=Tolerances(s.rtol, s.atol),
            scan_grid=s.scan, scan_candidates=s.scan_candidates, analysis="fixed_point",
            max_speed_mismatch=s.max_speed_mismatch, backend=s.backend,
        )  # fmt: skip
        return [np.append(fp.apex[self.problem.free], value) for fp in result.fixed_points]

    def labelled(self, branch: Branch) -> Branch:
        """The branch as the continuation labelled it."""
        return branch

    def row(self, point: BranchPoint) -> dict:
        """The point's row of ``branch_rows``."""
        (row,) = branch_rows(self.problem, Branch([point]))
        return row


def atlas_meta(hopper: Hopper, grid: AtlasGrid, settings: AtlasSettings) -> dict:
    """What an atlas store keeps beside its rows: the version, the robot, the grid, the settings,
    the units, the section's coordinates and the contact (bilateral: the maps' stance accepts any
    force; each cell's ``min_grf_z`` says whether its cycle needs the ground to pull)."""
    return {
        "contact": "bilateral",
        "version": __version__,
        "model": hopper.name,
        "source": hopper.source,
        "robot": hopper.spec.to_json(),
        "grid": grid.to_json(),
        "settings": settings.to_json(),
        "units": {**hopper.units, SPEED: SPEED_UNIT},
        "section": list(hopper.layout.section_names),
    }


def fingerprint(spec: HopperSpec | BodyAtlasSpec, grid: AtlasGrid, settings: AtlasSettings) -> str:
    """SHA-256 of everything the table depends on: the robot file and its overrides, the grid, the
    solver settings and the package version, and a body's search (``BodyAtlasSpec.search``)."""
    key = {
        "robot": spec.sha256,
        "overrides": list(spec.overrides),
        "grid": grid.to_json(),
        "settings": settings.to_json(),
        "version": __version__,
    }
    if isinstance(spec, BodyAtlasSpec):
        key["search"] = spec.search
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()

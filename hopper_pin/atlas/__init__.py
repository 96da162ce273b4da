"""Atlases: every fixed point over a grid of parameters, resumable, on a process pool or Dask,
for hoppers (``AtlasTask``) and bodies with several feet (``BodyAtlasTask``)."""

from hopper_pin.atlas.body_tasks import BodyAtlasSpec, BodyAtlasTask, BodySlice, body_atlas_meta
from hopper_pin.atlas.grid import AtlasGrid, AtlasSettings, Axis
from hopper_pin.atlas.slices import (
    CYCLE_COLUMNS,
    SliceProblem,
    SliceTask,
    cycles_in,
    is_cycle,
    run,
    solve_slice,
)
from hopper_pin.atlas.tasks import SCANS, AtlasTask, HopperSlice, atlas_meta, fingerprint

__all__ = [
    "CYCLE_COLUMNS",
    "SCANS",
    "AtlasGrid",
    "AtlasSettings",
    "AtlasTask",
    "Axis",
    "BodyAtlasSpec",
    "BodyAtlasTask",
    "BodySlice",
    "HopperSlice",
    "SliceProblem",
    "SliceTask",
    "atlas_meta",
    "body_atlas_meta",
    "cycles_in",
    "fingerprint",
    "is_cycle",
    "run",
    "solve_slice",
]

"""Atlases: every fixed point over a grid of parameters, resumable, on a process pool or Dask."""

from hopper_pin.atlas.tasks import (
    SCANS,
    AtlasGrid,
    AtlasSettings,
    AtlasTask,
    Axis,
    atlas_meta,
    cycles_in,
    fingerprint,
    run,
    solve_slice,
)

__all__ = [
    "SCANS",
    "AtlasGrid",
    "AtlasSettings",
    "AtlasTask",
    "Axis",
    "atlas_meta",
    "cycles_in",
    "fingerprint",
    "run",
    "solve_slice",
]

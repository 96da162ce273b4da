"""Atlases: every fixed point over a grid of parameters, resumable, on a process pool or Dask."""

from hopper_pin.atlas.run import (
    AtlasGrid,
    AtlasSettings,
    AtlasTask,
    Axis,
    cycles_in,
    fingerprint,
    run,
    solve_slice,
)
from hopper_pin.atlas.store import AtlasStore

__all__ = [
    "AtlasGrid",
    "AtlasSettings",
    "AtlasStore",
    "AtlasTask",
    "Axis",
    "cycles_in",
    "fingerprint",
    "run",
    "solve_slice",
]

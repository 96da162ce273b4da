"""
Map where gaits exist
=====================

An atlas: every fixed point of the apex map over a grid of speed and hip stiffness, each line
of the grid along speed followed by continuation. The command is
``hopper atlas --model chls --grid speed=4:6:5 --grid hip.stiffness=8:12:3``, on every core
(``--workers``) or a Dask cluster (``--scheduler``); this short form runs a small grid serially.
"""

import matplotlib.pyplot as plt

import hopper_pin as hp
from hopper_pin.atlas import SCANS, AtlasGrid, AtlasSettings, AtlasTask, Axis, cycles_in, run
from hopper_pin.viz import map_figures

hopper = hp.load("chls")
grid = AtlasGrid((Axis.parse("speed=4.5:5.5:3"), Axis.parse("hip.stiffness=8:12:2")))
settings = AtlasSettings(max_points=20, scan=SCANS["coarse"])  # the coarse scan: fewer starts
tasks = [AtlasTask(hopper.spec, grid, settings, i) for i in range(grid.tasks)]

# %%
# Run the slices
# --------------
# ``run`` hands each task to the executor (none: this process) and each finished slice's rows
# to ``consume``: one row per fixed point of a cell, per empty cell and per special point.
rows = []
run(tasks, lambda task, found: rows.extend(found))
print(f"{len(rows)} rows, {cycles_in(rows)} cycles")
for row in rows:
    if row["kind"] == "cell":
        print(
            f"speed {row['speed']:.2f} m/s, K_h {row['hip.stiffness']:.1f} Nm/rad: "
            f"|mu| {row['mu0_abs']:.3g}, passive {row['passive']}"
        )

# %%
# The stability map: colour is the spectral radius of each cell's most stable passive cycle.
units = {"speed": "m/s", "hip.stiffness": hopper.registry["hip.stiffness"].unit}
for fig in map_figures(rows, grid, "CHLS", units):
    manager = plt.figure().canvas.manager
    manager.canvas.figure = fig
    fig.set_canvas(manager.canvas)

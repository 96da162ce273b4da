"""Views of gaits: Meshcat scenes, matplotlib figures, the atlas page and text reports."""

from hopper_pin.viz.atlas_plots import atlas_html, best_cycles, map_figures
from hopper_pin.viz.meshcat_server import LoopbackBridge, main
from hopper_pin.viz.plots import (
    GrfInComFrame,
    branch_figure,
    energy_figure,
    grf_figure,
    grf_in_com_frame,
    height_words,
    multipliers_figure,
    phase_portraits,
    save,
    trajectories_figure,
    virtual_pivot_point,
)
from hopper_pin.viz.report import fixed_point_table, gait_table, parameter_lines
from hopper_pin.viz.scene import (
    Frames,
    HopperScene,
    MeshcatServer,
    frames_from,
    repeat_period,
    repeat_trace,
    stitch,
    write_html,
)

__all__ = [
    "Frames",
    "GrfInComFrame",
    "HopperScene",
    "LoopbackBridge",
    "MeshcatServer",
    "atlas_html",
    "best_cycles",
    "branch_figure",
    "energy_figure",
    "fixed_point_table",
    "frames_from",
    "gait_table",
    "grf_figure",
    "grf_in_com_frame",
    "height_words",
    "main",
    "map_figures",
    "multipliers_figure",
    "parameter_lines",
    "phase_portraits",
    "repeat_period",
    "repeat_trace",
    "save",
    "stitch",
    "trajectories_figure",
    "virtual_pivot_point",
    "write_html",
]

"""Views of gaits: Meshcat scenes and offline pages (``scene``), matplotlib figures (``plots``),
the atlas page and maps (``atlas_plots``), stabilized runs (``stabilized``) and text reports
(``report``).

The names are imported on first use (PEP 562): the Meshcat server, a child process started as
``python -m hopper_pin.viz.meshcat_server``, then loads none of the others.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_HOMES = {
    "atlas_html": "atlas_plots",
    "gait_figures": "atlas_plots",
    "map_figures": "atlas_plots",
    "GrfInComFrame": "plots",
    "branch_figure": "plots",
    "energy_figure": "plots",
    "grf_figure": "plots",
    "grf_in_com_frame": "plots",
    "height_words": "plots",
    "multipliers_figure": "plots",
    "phase_portraits": "plots",
    "save": "plots",
    "trajectories_figure": "plots",
    "virtual_pivot_point": "plots",
    "BodyFrames": "body_motion",
    "BodyMotion": "body_motion",
    "body_energy_figure": "body_plots",
    "body_forces_figure": "body_plots",
    "body_gait_figure": "body_plots",
    "body_trajectories_figure": "body_plots",
    "body_gait_table": "body_report",
    "BodyScene": "body_scene",
    "write_body_html": "body_scene",
    "draw_gait_diagram": "gait_diagram",
    "fixed_point_table": "report",
    "gait_table": "report",
    "parameter_lines": "report",
    "simulation_table": "report",
    "Frames": "scene",
    "HopperScene": "scene",
    "MeshcatServer": "scene",
    "frames_from": "scene",
    "repeat_period": "scene",
    "repeat_trace": "scene",
    "stitch": "scene",
    "write_html": "scene",
    "StabilizedView": "stabilized",
    "stabilized_frames": "stabilized",
}

if TYPE_CHECKING:
    from hopper_pin.viz.atlas_plots import atlas_html, gait_figures, map_figures
    from hopper_pin.viz.body_motion import BodyFrames, BodyMotion
    from hopper_pin.viz.body_plots import (
        body_energy_figure,
        body_forces_figure,
        body_gait_figure,
        body_trajectories_figure,
    )
    from hopper_pin.viz.body_report import body_gait_table
    from hopper_pin.viz.body_scene import BodyScene, write_body_html
    from hopper_pin.viz.gait_diagram import draw_gait_diagram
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
    from hopper_pin.viz.report import fixed_point_table, gait_table, parameter_lines, simulation_table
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
    from hopper_pin.viz.stabilized import StabilizedView, stabilized_frames


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'hopper_pin.viz' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"hopper_pin.viz.{_HOMES[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "BodyFrames",
    "BodyMotion",
    "BodyScene",
    "Frames",
    "GrfInComFrame",
    "HopperScene",
    "MeshcatServer",
    "StabilizedView",
    "atlas_html",
    "body_energy_figure",
    "body_forces_figure",
    "body_gait_figure",
    "body_gait_table",
    "body_trajectories_figure",
    "branch_figure",
    "draw_gait_diagram",
    "energy_figure",
    "fixed_point_table",
    "frames_from",
    "gait_figures",
    "gait_table",
    "grf_figure",
    "grf_in_com_frame",
    "height_words",
    "map_figures",
    "multipliers_figure",
    "parameter_lines",
    "phase_portraits",
    "repeat_period",
    "repeat_trace",
    "save",
    "simulation_table",
    "stabilized_frames",
    "stitch",
    "trajectories_figure",
    "virtual_pivot_point",
    "write_body_html",
    "write_html",
]

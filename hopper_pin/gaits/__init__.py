"""Fixed points of the return map: Newton (the one iteration, ``newton_method``), the scans for
starts (a hopper's, a body's), stability, :func:`find_gait` and :func:`search_body_gait`."""

from hopper_pin.gaits.analysis import (
    CycleMeasures,
    Eigenvalues,
    apex_energy,
    cycle_measures,
    eigen_analysis,
    energy_gradient,
    leg_angle,
    leg_length,
    touchdown_slip,
)
from hopper_pin.gaits.body_gaits import BodyGait, SectionEquations, find_body_gait
from hopper_pin.gaits.body_starts import (
    BodyScan,
    NoStart,
    SearchStart,
    held_values,
    scan_body,
    search_body_gait,
    search_start,
)
from hopper_pin.gaits.find import FixedPoint, GaitResult, analyse, find_gait
from hopper_pin.gaits.footfalls import ContactEvent, Footfalls
from hopper_pin.gaits.gait_names import GAIT_NAMES, gait_name
from hopper_pin.gaits.newton_method import NewtonResult, NewtonStatus
from hopper_pin.gaits.solver import GaitProblem, newton, newton_free_parameter
from hopper_pin.gaits.starts import ScanGrid, scan

__all__ = [
    "BodyGait",
    "BodyScan",
    "ContactEvent",
    "CycleMeasures",
    "Eigenvalues",
    "FixedPoint",
    "Footfalls",
    "GAIT_NAMES",
    "GaitProblem",
    "GaitResult",
    "NewtonResult",
    "NewtonStatus",
    "NoStart",
    "ScanGrid",
    "SearchStart",
    "SectionEquations",
    "analyse",
    "apex_energy",
    "cycle_measures",
    "eigen_analysis",
    "energy_gradient",
    "find_body_gait",
    "find_gait",
    "gait_name",
    "held_values",
    "leg_angle",
    "leg_length",
    "newton",
    "newton_free_parameter",
    "scan",
    "scan_body",
    "search_body_gait",
    "search_start",
    "touchdown_slip",
]

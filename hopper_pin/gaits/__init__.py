"""Fixed points of the return map: Newton (the one iteration, ``newton_method``), the scan for
starts, stability and :func:`find_gait`."""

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
from hopper_pin.gaits.find import FixedPoint, GaitResult, analyse, find_gait
from hopper_pin.gaits.newton_method import NewtonResult, NewtonStatus
from hopper_pin.gaits.solver import GaitProblem, newton, newton_free_parameter
from hopper_pin.gaits.starts import ScanGrid, scan

__all__ = [
    "CycleMeasures",
    "Eigenvalues",
    "FixedPoint",
    "GaitProblem",
    "GaitResult",
    "NewtonResult",
    "NewtonStatus",
    "ScanGrid",
    "analyse",
    "apex_energy",
    "cycle_measures",
    "eigen_analysis",
    "energy_gradient",
    "find_gait",
    "leg_angle",
    "leg_length",
    "newton",
    "newton_free_parameter",
    "scan",
    "touchdown_slip",
]

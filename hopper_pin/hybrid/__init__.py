"""The hybrid system as data (events, guards, resets, the apex section, the phase table), its
simulation (the Python path), its recorded trajectories and its variational equations."""

from hopper_pin.hybrid.engine import Engine
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, Name, PhaseName
from hopper_pin.hybrid.guards import Guard, coordinate_guard
from hopper_pin.hybrid.phases import Exit, HybridSystem, Phase, PhaseDynamics, hopper_system
from hopper_pin.hybrid.recording import FLIGHT, STANCE, Recorder, Trajectory
from hopper_pin.hybrid.resets import ImpactReset, LiftoffReset
from hopper_pin.hybrid.section import ApexSection
from hopper_pin.hybrid.simulation import (
    Simulation,
    Step,
    apex_fall,
    collapsed_leg_length,
    phase_fall,
    simulate,
)
from hopper_pin.hybrid.variational import Perturbed, VariationalResult, variational_monodromy

__all__ = [
    "FLIGHT",
    "STANCE",
    "ApexSection",
    "Engine",
    "Event",
    "EventKind",
    "Exit",
    "Fall",
    "FallReason",
    "Guard",
    "HybridSystem",
    "ImpactReset",
    "LiftoffReset",
    "Name",
    "Perturbed",
    "Phase",
    "PhaseDynamics",
    "PhaseName",
    "Recorder",
    "Simulation",
    "Step",
    "Trajectory",
    "VariationalResult",
    "apex_fall",
    "collapsed_leg_length",
    "coordinate_guard",
    "hopper_system",
    "phase_fall",
    "simulate",
    "variational_monodromy",
]

"""The hybrid system as data (events, guards, resets, the phase table), the engine contract, its
simulation (the Python path's table walk and the one controller loop), its recorded trajectories
and its variational equations."""

from hopper_pin.hybrid.body_events import BodyEvent, BodyFall, Stride
from hopper_pin.hybrid.engine import Engine, Part, Stepper
from hopper_pin.hybrid.events import Event, EventKind, Fall, FallReason, Name, PhaseName
from hopper_pin.hybrid.guards import Guard, coordinate_guard
from hopper_pin.hybrid.phases import Exit, HybridSystem, Phase, PhaseDynamics, hopper_system
from hopper_pin.hybrid.recording import FLIGHT, STANCE, Recorder, Trajectory
from hopper_pin.hybrid.resets import ImpactReset, LiftoffReset
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.hybrid.simulation import (
    CONTACTS,
    MAX_PHASE_EVALUATIONS,
    MAX_PHASE_TIME,
    Simulation,
    Step,
    Work,
    collapsed_leg_length,
    run_steps,
    simulate,
)
from hopper_pin.hybrid.strides import StrideWalk
from hopper_pin.hybrid.table_walk import TableWalk, apex_fall, phase_fall
from hopper_pin.hybrid.variational import Perturbed, VariationalResult, variational_monodromy

__all__ = [
    "BodyEvent",
    "BodyFall",
    "Engine",
    "Event",
    "EventKind",
    "Exit",
    "FLIGHT",
    "Fall",
    "FallReason",
    "Guard",
    "HybridSystem",
    "ImpactReset",
    "LiftoffReset",
    "MAX_PHASE_EVALUATIONS",
    "MAX_PHASE_TIME",
    "Name",
    "Part",
    "Perturbed",
    "Phase",
    "PhaseDynamics",
    "PhaseName",
    "Recorder",
    "STANCE",
    "Section",
    "Simulation",
    "Step",
    "Work",
    "CONTACTS",
    "Stepper",
    "Stride",
    "StrideWalk",
    "Symmetry",
    "TableWalk",
    "Trajectory",
    "VariationalResult",
    "apex_fall",
    "collapsed_leg_length",
    "coordinate_guard",
    "hopper_system",
    "phase_fall",
    "run_steps",
    "simulate",
    "variational_monodromy",
]

"""Pseudo-arclength continuation of gaits, special points and branch switching."""

from hopper_pin.continuation.body_branches import BodyBranch, body_branch_rows, label_footfall_changes
from hopper_pin.continuation.engine import (
    CHORD_ITERATIONS,
    CHORD_RATE,
    LABELS,
    MONITORS,
    Branch,
    BranchPoint,
    BranchProblem,
    both_ways,
    continue_branch,
    evaluate_point,
)
from hopper_pin.continuation.gait_branches import (
    DoubledGaitBranch,
    GaitBranch,
    branch_rows,
    switch_gait_branch,
)
from hopper_pin.continuation.switching import crossing_tangent, doubling_tangent, switch_branch

__all__ = [
    "BodyBranch",
    "Branch",
    "BranchPoint",
    "BranchProblem",
    "CHORD_ITERATIONS",
    "CHORD_RATE",
    "DoubledGaitBranch",
    "GaitBranch",
    "LABELS",
    "MONITORS",
    "body_branch_rows",
    "both_ways",
    "branch_rows",
    "continue_branch",
    "crossing_tangent",
    "doubling_tangent",
    "evaluate_point",
    "label_footfall_changes",
    "switch_branch",
    "switch_gait_branch",
]

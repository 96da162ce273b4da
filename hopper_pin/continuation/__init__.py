"""Pseudo-arclength continuation of gaits, special points and branch switching."""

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
    crossing_tangent,
    doubling_tangent,
    evaluate_point,
    switch_branch,
)
from hopper_pin.continuation.gait_branches import (
    DoubledGaitBranch,
    GaitBranch,
    branch_rows,
    switch_gait_branch,
)

__all__ = [
    "CHORD_ITERATIONS",
    "CHORD_RATE",
    "LABELS",
    "MONITORS",
    "Branch",
    "BranchPoint",
    "BranchProblem",
    "DoubledGaitBranch",
    "GaitBranch",
    "both_ways",
    "branch_rows",
    "continue_branch",
    "crossing_tangent",
    "doubling_tangent",
    "evaluate_point",
    "switch_branch",
    "switch_gait_branch",
]

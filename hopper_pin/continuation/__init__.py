"""Pseudo-arclength continuation of gaits, special points and branch switching."""

from hopper_pin.continuation.branches import (
    Branch,
    BranchPoint,
    BranchProblem,
    DoubledGaitBranch,
    GaitBranch,
    both_ways,
    branch_rows,
    continue_branch,
    crossing_tangent,
    doubling_tangent,
    switch_branch,
    switch_gait_branch,
)

__all__ = [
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
    "switch_branch",
    "switch_gait_branch",
]

"""Result files: every JSON payload (with its schema under ``schemas/``), CSV and Parquet tables,
read and written. Reading never runs code and never opens another file."""

from hopper_pin.io.atlas_store import AtlasStore
from hopper_pin.io.body_results import (
    body_branch_to_json,
    body_gait_to_json,
    body_robot_from_json,
    body_start_from_json,
)
from hopper_pin.io.body_stabilized import body_stabilized_to_json
from hopper_pin.io.branches import branch_point_from_json, branch_point_to_json, branch_to_json
from hopper_pin.io.closed_loop import stabilize_to_json
from hopper_pin.io.results import (
    check_writable,
    complex_from_json,
    complex_to_json,
    gait_result_from_json,
    gait_result_to_json,
    read_json,
    simulation_from_json,
    simulation_to_json,
    strict_json,
    write,
    write_table,
)

__all__ = [
    "AtlasStore",
    "body_branch_to_json",
    "body_gait_to_json",
    "body_robot_from_json",
    "body_stabilized_to_json",
    "body_start_from_json",
    "branch_point_from_json",
    "branch_point_to_json",
    "branch_to_json",
    "check_writable",
    "complex_from_json",
    "complex_to_json",
    "gait_result_from_json",
    "gait_result_to_json",
    "read_json",
    "simulation_from_json",
    "simulation_to_json",
    "stabilize_to_json",
    "strict_json",
    "write",
    "write_table",
]

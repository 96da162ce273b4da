"""Result files: JSON (with schemas), CSV and Parquet payloads, read and written."""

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
    "check_writable",
    "complex_from_json",
    "complex_to_json",
    "gait_result_from_json",
    "gait_result_to_json",
    "read_json",
    "simulation_from_json",
    "simulation_to_json",
    "strict_json",
    "write",
    "write_table",
]

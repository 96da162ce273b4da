"""The engines that run the hybrid system: the Python reference path (``hopper_pin.dynamics``),
the compiled core (C++ on Pinocchio's C++ API, ``_core/``) and its generated tier (CasADi code
compiled per model, ``codegen``)."""

from hopper_pin.engine.codegen import unavailable as generated_unavailable
from hopper_pin.engine.compiled import CompiledDynamics, GeneratedDynamics, backend, backend_name, unavailable

__all__ = [
    "CompiledDynamics",
    "GeneratedDynamics",
    "backend",
    "backend_name",
    "generated_unavailable",
    "unavailable",
]

"""The apex return map and its monodromy."""

from hopper_pin.maps.poincare import (
    ApexMap,
    MapValue,
    Monodromy,
    ReturnMap,
    central_jacobian,
    monodromy,
    parameter_steps,
    return_map,
)

__all__ = [
    "ApexMap",
    "MapValue",
    "Monodromy",
    "ReturnMap",
    "central_jacobian",
    "monodromy",
    "parameter_steps",
    "return_map",
]

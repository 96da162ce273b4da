"""What continuation and atlases vary: a numeric model parameter, or the forward speed at apex.

The forward speed ``xdot`` at apex, named :data:`SPEED`, is a coordinate of the apex section,
not a parameter of the model: it is not in the registry and ``--set`` refuses it (``--speed``
sets it). A branch or an atlas axis in it moves the apex state where one in a registry
parameter moves the model. :class:`Varied` is the one place that tells the two apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hopper_pin.model.hopper import Hopper

SPEED = "speed"
"""The varied name of the forward speed at apex."""
SPEED_COORDINATE = "xdot"
"""The apex section coordinate that :data:`SPEED` names."""
SPEED_UNIT = "m/s"


def is_section_coordinate(name: str) -> bool:
    """Whether a varied name is the section's forward speed (else it names a model parameter)."""
    return name == SPEED


def numeric_parameters(hopper: Hopper) -> list[str]:
    """The registry names a branch, an axis, ``--free`` or ``--inputs`` may take: every
    parameter but the spring laws, in the registry's order."""
    return [k for k, p in hopper.registry.items() if p.numeric]


def split(values: Mapping[str, float], speed: float) -> tuple[dict[str, float], float]:
    """The model parameters among ``values`` (varied name -> value) and the section speed
    (m/s): ``values``' own, else ``speed``."""
    parameters = {k: v for k, v in values.items() if not is_section_coordinate(k)}
    return parameters, float(values.get(SPEED, speed))


@dataclass(frozen=True)
class Varied:
    """One varied name: :data:`SPEED` or a numeric registry parameter."""

    name: str

    @property
    def on_section(self) -> bool:
        """Whether this is the section's forward speed."""
        return is_section_coordinate(self.name)

    @property
    def wrt(self) -> tuple[str, ...]:
        """The model parameters it moves: none for the speed, else its own name."""
        return () if self.on_section else (self.name,)

    def known(self, hopper: Hopper) -> bool:
        """Whether ``hopper`` can vary it (the speed, or one of :func:`numeric_parameters`)."""
        return self.on_section or self.name in numeric_parameters(hopper)

    def parameters(self, value: float) -> dict[str, float]:
        """The model parameters set with the name at ``value`` (registry units)."""
        return {} if self.on_section else {self.name: float(value)}

    def section_speed(self, value: float, speed: float) -> float:
        """The section's forward speed (m/s) with the name at ``value``: ``value`` for the speed,
        else the held ``speed``."""
        return value if self.on_section else speed

    def value(self, hopper: Hopper, apex: np.ndarray | None, speed: float) -> float:
        """The name's value: the speed from the section state ``apex`` (``speed`` where there is
        none), a parameter from the model (registry units)."""
        if not self.on_section:
            return float(hopper.value(self.name))
        return float(speed if apex is None else apex[hopper.layout.index(SPEED_COORDINATE)])

    def at(self, hopper: Hopper, value: float, speed: float) -> tuple[Hopper, float]:
        """The hopper and the section speed (m/s) with the name at ``value``."""
        if self.on_section:
            return hopper, float(value)
        return hopper.with_parameters(self.parameters(value)), speed

"""Robot files and the model they describe: the loaders, :class:`Hopper` and :class:`HopperSpec`,
the parsed description, the parameter registry, springs, the state layout and what continuation
varies (a parameter or the section's speed)."""

from hopper_pin.model.files import (
    Description,
    FootSpec,
    GuessSpec,
    Inertial,
    JointSpec,
    SpringSpec,
    robots_dir,
)
from hopper_pin.model.hopper import Foot, Hopper, HopperSpec, from_description, from_urdf, load
from hopper_pin.model.layout import StateLayout
from hopper_pin.model.registry import Parameter
from hopper_pin.model.springs import Spring, SpringLaw, law
from hopper_pin.model.varied import SPEED, Varied

__all__ = [
    "SPEED",
    "Description",
    "Foot",
    "FootSpec",
    "GuessSpec",
    "Hopper",
    "HopperSpec",
    "Inertial",
    "JointSpec",
    "Parameter",
    "Spring",
    "SpringLaw",
    "SpringSpec",
    "StateLayout",
    "Varied",
    "from_description",
    "from_urdf",
    "law",
    "load",
    "robots_dir",
]

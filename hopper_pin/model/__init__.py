"""Robot files and the model they describe: the loaders, :class:`Hopper` and :class:`HopperSpec`,
the parsed description, the parameter registry, springs and the state layout."""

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

__all__ = [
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
    "from_description",
    "from_urdf",
    "law",
    "load",
    "robots_dir",
]

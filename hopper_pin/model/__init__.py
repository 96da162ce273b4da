"""Robot files and the model they describe: the loader and its checks, the parameter registry, springs, the state layout, :class:`Hopper` and :class:`HopperSpec`."""

from hopper_pin.model.files import (
    Description,
    FootSpec,
    GuessSpec,
    Inertial,
    JointSpec,
    SpringSpec,
    bounded,
    check_inertia,
    number,
    parse,
    read,
    robots_dir,
    rotation,
)
from hopper_pin.model.hopper import (
    Foot,
    Hopper,
    check_rest_leg,
    from_description,
    from_urdf,
    load,
    mass_matrix,
)
from hopper_pin.model.layout import StateLayout
from hopper_pin.model.registry import Parameter, build, stiffness_unit
from hopper_pin.model.spec import HopperSpec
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
    "bounded",
    "build",
    "check_inertia",
    "check_rest_leg",
    "from_description",
    "from_urdf",
    "law",
    "load",
    "mass_matrix",
    "number",
    "parse",
    "read",
    "robots_dir",
    "rotation",
    "stiffness_unit",
]

"""hopper-pin: passive gaits of one-legged hopping robots on Pinocchio, driven by URDF.

Typical use::

    import hopper_pin
    hopper = hopper_pin.load("utcs", overrides={"foot.radius": 0.05})
    result = hopper_pin.find_gait(hopper, speed=5.0)
"""

from ._version import __version__
from .dynamics import PinocchioDynamics
from .errors import HopperModelError, InputError
from .events import EventKind, FallReason, PhaseName
from .gait import FixedPoint, GaitResult, find_gait
from .hybrid import Simulation, simulate
from .model import Hopper, load
from .poincare import ApexMap, MapValue, Monodromy, ReturnMap, monodromy, return_map
from .search import GaitProblem, NewtonStatus, newton
from .spec import HopperSpec
from .state import StateLayout

__all__ = [
    "ApexMap",
    "EventKind",
    "FallReason",
    "FixedPoint",
    "GaitProblem",
    "GaitResult",
    "Hopper",
    "HopperModelError",
    "HopperSpec",
    "InputError",
    "MapValue",
    "Monodromy",
    "NewtonStatus",
    "PhaseName",
    "PinocchioDynamics",
    "ReturnMap",
    "Simulation",
    "StateLayout",
    "__version__",
    "find_gait",
    "load",
    "monodromy",
    "newton",
    "return_map",
    "simulate",
]

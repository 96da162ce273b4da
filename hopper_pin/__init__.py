"""hopper-pin: passive gaits of one-legged hopping robots on Pinocchio, driven by URDF.

Typical use::

    import hopper_pin
    hopper = hopper_pin.load("utcs", overrides={"foot.radius": 0.05})
    result = hopper_pin.find_gait(hopper, speed=5.0)
"""

__version__ = "0.1.0"

from .dynamics import PinocchioDynamics  # noqa: E402
from .gait import GaitResult, find_gait  # noqa: E402
from .hybrid import Simulation, simulate  # noqa: E402
from .model import PARAMETER_NAMES, Hopper, HopperModelError, load  # noqa: E402
from .poincare import return_map  # noqa: E402
from .search import monodromy, newton  # noqa: E402

__all__ = [
    "PARAMETER_NAMES",
    "GaitResult",
    "Hopper",
    "HopperModelError",
    "PinocchioDynamics",
    "Simulation",
    "find_gait",
    "load",
    "monodromy",
    "newton",
    "return_map",
    "simulate",
]

"""The defaults and limits that the library's layers and the command line share, in one place.

Standard library only, so that the ``hopper`` command's parsers read their defaults from here
without loading Pinocchio, NumPy or SciPy. Tolerances are solve_ivp's (relative, absolute);
speeds in m/s.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from hopper_pin.errors import InputError

MODEL_NAMES = ("chls", "chcs", "utls", "utcs", "utes")
"""The paper's five models, bundled as ``robots/NAME.urdf``."""

DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-10
"""The integration tolerances of a simulation and a return map (the paper's)."""
RTOL_MIN = 100 * sys.float_info.epsilon
"""solve_ivp raises anything tighter to this (with a warning)."""
TOL_MAX = 1e-3
"""Looser tolerances misplace the events and the results mean nothing."""

VARIATIONAL_RTOL = 1e-12
VARIATIONAL_ATOL = 1e-14
"""The tolerances of the variational equations (the exact monodromy)."""
FD_RTOL = 1e-10
FD_ATOL = 1e-12
"""The tolerances of the return maps whose central differences give the ``fd`` monodromy."""
DEFAULT_EPS = 1e-6
"""The central differences' relative step."""
MONODROMY_METHODS = ("variational", "fd")
"""The ways of computing a monodromy matrix: the variational equations, or central differences."""
DEFAULT_MONODROMY = "variational"
"""How Newton's Jacobian and the monodromy are computed: the variational equations with
saltation matrices (exact) or central differences."""

DEFAULT_SPEED = 5.0
"""m/s, the paper's forward speed."""
MAX_SPEED = 100.0
"""m/s: the largest forward speed searched (a hopper of the paper's size runs at 3.5-8 m/s)."""
BODY_MAX_MISMATCH = 1e-6
"""m, rad, m/s, rad/s: a body's fixed point is a cycle only if its whole section state comes back
to within this (its integration error is far smaller; a walker given a wrong speed is not)."""
SCAN_POINTS = 1024
"""States a body's scan ranks by default (``gaits/body_starts.py``; a power of 2 for Sobol's balance)."""
MAX_SCAN_POINTS = 65536
"""The most states a body's scan takes (``--scan-points``)."""
SCAN_CANDIDATES = 8
"""The best states of a body's scan that Newton starts from, in turn until one finds a cycle."""
DEFAULT_MAX_SPEED_MISMATCH = 1e-3
"""m/s: a fixed point is a passive cycle only if ``xdot`` comes back to within this."""
SURVIVAL_CAP = 50
"""Steps of the open-loop run from a fixed point that count as surviving."""
ANALYSES = ("fixed_point", "stability", "full")
"""How much :func:`~hopper_pin.gaits.find_gait` computes at each fixed point."""

BACKENDS = ("auto", "python", "compiled", "generated")
"""The engines of a return map: the compiled core where installed (auto), the Python reference
path, the core, the core on generated code."""

SCAN_GRIDS = ("default", "coarse")
"""The atlas's scan grids where no branch reached (``hopper atlas --scan``)."""

CONTACT_MODELS = ("unilateral", "bilateral")
"""How a body's ground acts at an impact: a stance foot that would be pulled leaves it
(unilateral), or stays (bilateral)."""

DEFAULT_INPUTS = ("hip.rest", "leg.rest", "hip.rest@touchdown", "leg.rest@bottom")
"""The step-to-step controller's default inputs."""
LQR_R = 10.0
"""The default input weight of ``lqr``, ``lqr-within`` and ``mpc`` (times the identity; the state
weight is the identity)."""


def check_tolerances(rtol: float, atol: float, names: tuple[str, str] = ("rtol", "atol")) -> None:
    """InputError unless ``RTOL_MIN <= rtol <= TOL_MAX`` and ``0 < atol <= TOL_MAX``."""
    if not RTOL_MIN <= rtol <= TOL_MAX:
        raise InputError(
            f"{names[0]}: expected {RTOL_MIN:.1e} <= {names[0]} <= {TOL_MAX:g} (solve_ivp honours nothing "
            f"tighter; looser misplaces the events), got {rtol:g}"
        )
    if not 0 < atol <= TOL_MAX:
        raise InputError(f"{names[1]}: expected 0 < {names[1]} <= {TOL_MAX:g}, got {atol:g}")


@dataclass(frozen=True)
class Tolerances:
    """solve_ivp's tolerances of the return map, ``rtol`` and ``atol`` (in the state's units: m,
    rad, m/s, rad/s), and of the maps a central difference takes, ``fd_rtol`` and ``fd_atol``
    (tighter, so that the differences over ``2 eps`` are not round-off); checked as
    :func:`check_tolerances` says."""

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    fd_rtol: float = FD_RTOL
    fd_atol: float = FD_ATOL

    def __post_init__(self) -> None:
        check_tolerances(self.rtol, self.atol)
        check_tolerances(self.fd_rtol, self.fd_atol, ("fd_rtol", "fd_atol"))


@dataclass(frozen=True)
class NewtonOptions:
    """Newton's method of the gait search: the first step length ``rho`` (0 < rho <= 1, halved
    while a trial point falls or does not lower the residual), the tolerance ``tol`` on
    ``max|P(x) - x|`` (in the section's units: m, rad, m/s, rad/s), at most ``max_iter`` steps,
    and the central-difference step ``eps`` on the section coordinates (a parameter ``p`` gets
    ``eps * max(1, |p|)``)."""

    rho: float = 1.0
    tol: float = 1e-10
    max_iter: int = 30
    eps: float = DEFAULT_EPS

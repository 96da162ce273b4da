"""Spring laws and springs.

A law maps the deflection ``delta = rest - q`` and a stiffness ``k`` to the generalized force
``u = dU/d(delta)`` (so that ``u = -dU/dq``) and to the potential ``U``. Units follow the joint:
N and J for the prismatic leg (k in N/m), Nm and J for the revolute hip (k in Nm/rad for the
linear law, Nm/rad^3 for the cubic law, Nm for the exponential law).

Adding a law is one function pair and one entry in :data:`LAWS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType


@dataclass(frozen=True)
class SpringLaw:
    """A spring characteristic: generalized force and potential as functions of (delta, k)."""

    name: str
    force: Callable[[float, float], float]
    potential: Callable[[float, float], float]
    formula: str
    stiffness: Callable[[float, float], float]
    """``du/d(delta)``, the law's tangent stiffness."""


def _sinh(d: float) -> float:
    """``sinh`` that overflows to an infinity of the right sign instead of raising (an absurd
    state then ends its simulation as ``not_finite`` instead of as an error)."""
    try:
        return math.sinh(d)
    except OverflowError:
        return math.copysign(math.inf, d)


def _power(d: float, n: int) -> float:
    """``d ** n`` (the same rounding as before), an infinity instead of OverflowError."""
    try:
        return d**n
    except OverflowError:
        return math.copysign(math.inf, d) if n % 2 else math.inf


def _cosh(d: float) -> float:
    try:
        return math.cosh(d)
    except OverflowError:
        return math.inf


LAWS = MappingProxyType(
    {
        "linear": SpringLaw(
            "linear", lambda d, k: k * d, lambda d, k: 0.5 * k * d * d, "u = k (q0 - q)", lambda d, k: k
        ),
        "cubic": SpringLaw(
            "cubic",
            lambda d, k: k * _power(d, 3),
            lambda d, k: 0.25 * k * _power(d, 4),
            "u = k (q0 - q)^3",
            lambda d, k: 3.0 * k * d * d,
        ),
        "exponential": SpringLaw(
            "exponential",
            lambda d, k: 2.0 * k * _sinh(d),
            lambda d, k: 2.0 * k * (_cosh(d) - 1.0),
            "u = k (exp(q0 - q) - exp(-(q0 - q)))",
            lambda d, k: 2.0 * k * _cosh(d),
        ),
    }
)


def law(name: str) -> SpringLaw:
    """The registered law called ``name``; ValueError naming the known laws otherwise."""
    try:
        return LAWS[name]
    except KeyError:
        raise ValueError(f"unknown spring law {name!r}; expected one of {', '.join(LAWS)}") from None


@dataclass(frozen=True)
class Spring:
    """A spring on one joint: ``force(q)`` is the generalized force, ``energy(q)`` its potential.

    ``index`` is the joint's coordinate in ``q``.
    """

    joint: str
    law: SpringLaw
    stiffness: float
    rest: float
    index: int = -1

    def force(self, q: float) -> float:
        return self.law.force(self.rest - q, self.stiffness)

    def energy(self, q: float) -> float:
        return self.law.potential(self.rest - q, self.stiffness)

    def dforce(self, q: float) -> float:
        """``du/dq`` (note the sign: ``-du/d(delta)``)."""
        return -self.law.stiffness(self.rest - q, self.stiffness)

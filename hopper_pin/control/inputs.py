"""The inputs of step-to-step control, when within the step each is set, and the controller that
holds them fixed.

Inputs are registry parameters set once per step, at apex (``hip.rest``), right after the
touchdown impact (``hip.rest@touchdown``) or at the bottom of the stance (``leg.rest@bottom``,
``hybrid.Controller``). The latter two change a loaded spring's stored energy at once, linearly
in the change (the hip spring at touchdown by ``-K_h (phi - phi0) delta``, the leg spring at the
bottom by ``-k (l - l0) delta``, with its deflection near the largest), so they can hold the
speed against the losses (a parameter held from apex over a whole step does no work to first
order).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hopper_pin.errors import InputError
from hopper_pin.model.hopper import Hopper
from hopper_pin.model.varied import numeric_parameters

AT_TOUCHDOWN, AT_BOTTOM = "@touchdown", "@bottom"
"""Input timings within a step (an input without one is set at apex)."""


def base_name(name: str) -> str:
    """The registry parameter of the input ``name`` (``NAME``, ``NAME@touchdown`` or ``NAME@bottom``)."""
    for timing in (AT_TOUCHDOWN, AT_BOTTOM):
        if name.endswith(timing):
            return name.removesuffix(timing)
    return name


def within_step(name: str) -> bool:
    """Whether the input ``name`` is set within the step (at touchdown or at the bottom), where a
    loaded spring's rest changes the energy."""
    return name != base_name(name)


@dataclass(frozen=True)
class StepInputs:
    """Input names (``NAME`` at apex, ``NAME@touchdown`` right after the impact, ``NAME@bottom``
    at the bottom of the stance) and their bounds (low, high)."""

    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]

    @classmethod
    def parse(
        cls, hopper: Hopper, names: Sequence[str], bounds: Mapping[str, tuple[float, float]] | None = None
    ) -> StepInputs:
        numeric = numeric_parameters(hopper)
        out = []
        for name in names:
            if base_name(name) not in numeric:
                raise InputError(
                    f"--inputs {name}: expected NAME, NAME@touchdown or NAME@bottom with NAME one of "
                    f"{', '.join(numeric)}"
                )
            out.append(name)
        if len(set(out)) != len(out) or not out:
            raise InputError(f"--inputs: expected distinct names, got {', '.join(names) or 'none'}")
        b = bounds or {}
        return cls(tuple(out), tuple(b.get(n, (-np.inf, np.inf)) for n in out))

    @property
    def at_bottom(self) -> bool:
        """Whether any input is set at the bottom of the stance (the stance is then split there)."""
        return any(n.endswith(AT_BOTTOM) for n in self.names)

    def split(self, u: np.ndarray) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
        """``(at apex, at touchdown, at the bottom)`` parameter values of the input vector ``u``."""
        out: tuple[dict[str, float], ...] = ({}, {}, {})
        for name, value in zip(self.names, u):
            i = 1 if name.endswith(AT_TOUCHDOWN) else 2 if name.endswith(AT_BOTTOM) else 0
            out[i][base_name(name)] = float(value)
        return out

    def clip(self, u: np.ndarray) -> np.ndarray:
        low, high = np.array(self.bounds).T
        return np.clip(u, low, high)


def default_bounds(hopper: Hopper, names: Sequence[str]) -> dict[str, tuple[float, float]]:
    """The default bounds of the inputs ``names`` (``NAME`` or ``NAME@touchdown``): a rest angle
    within 0.3 rad of the model's value, a rest length within 10 %, anything else within a
    factor 2."""
    out = {}
    for name in names:
        base = base_name(name)
        kind = "rest" if base.endswith(".rest") else ""
        out[name] = default_bound(float(hopper.value(base)), hopper.units.get(base, ""), kind)
    return out


ANGLE_BOUND = 0.3
"""rad: how far an angle input (a rest angle, a body's angle of attack) may go from its value."""


def default_bound(value: float, unit: str, kind: str) -> tuple[float, float]:
    """The default bounds of an input of registry field ``kind`` (``rest``, ``attack``, ...) at
    ``value`` in ``unit``: an angle (``rest`` or ``attack`` in rad) within :data:`ANGLE_BOUND`
    rad of it, a rest length within 10 %, anything else within a factor 2."""
    v = float(value)
    if kind in ("rest", "attack") and unit == "rad":
        return (v - ANGLE_BOUND, v + ANGLE_BOUND)
    if kind == "rest":
        return (0.9 * v, 1.1 * v)
    low, high = sorted((0.5 * v, 2.0 * v))
    return (low, high)


class Fixed:
    """A controller that sets the same inputs every step (the step map at fixed ``u``).

    Parameters
    ----------
    inputs : StepInputs
        The inputs' names, which say when each is set (at apex, right after the touchdown impact
        or at the bottom of the stance); their bounds are not applied.
    u : numpy.ndarray
        The inputs' values, one per name of ``inputs``, each in its registry parameter's unit
        (rad for a rest angle, m for a rest length, ...).

    Attributes
    ----------
    apex, touchdown, bottom : dict of str to float
        The registry parameters set at apex, right after the touchdown impact and at the bottom
        of the stance, with their values (units as ``u``).
    at_bottom : callable or None
        ``at_bottom(k, y)``, the parameters set at the bottom, None when no input is set there
        (``hybrid.simulate`` then does not split the stance).
    """

    def __init__(self, inputs: StepInputs, u: np.ndarray) -> None:
        self.apex, self.touchdown, self.bottom = inputs.split(u)
        self.at_bottom = self._at_bottom if inputs.at_bottom else None

    def __call__(self, k: int, apex: np.ndarray) -> dict[str, float]:
        return self.apex

    def at_touchdown(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self.touchdown

    def _at_bottom(self, k: int, y: np.ndarray) -> dict[str, float]:
        return self.bottom

"""The return map of a body with several feet on a section, and its coordinates.

The section state keeps every coordinate and rate of the full state except ``x`` and the
coordinates held in the section's contact mode (the massless legs in the air); on the apex also
``zdot`` (0 there). Every state of the section comes back with the map's structure: at the
start the map puts the state on the section, which is the identity on states the map returns:

* apex: ``zdot = 0`` and the held legs at their hold;
* touchdown or midstance of a foot: the held legs at their hold, ``z`` such that that foot's
  sphere touches the ground, and the rates projected by the inelastic impact of the mode's feet
  (``J v = 0`` for every stance foot).

The directions this takes away are multipliers 0 of the map's Jacobian (the *trivial* ones);
the others are the gait's. With a symmetry the map is the half stride followed by the
relabeling. :meth:`StrideMap.jacobian` is the map's exact derivative: the start's (the hold, the
foot put on the ground and the impact projection, each differentiated), the stride's
(``hybrid/stride_variational.py``) and the relabeling's. Lengths in m, angles in rad, rates per s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hopper_pin.dynamics.contact_derivatives import ContactDerivatives
from hopper_pin.engine.compiled_strides import stride_walk
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.hybrid.body_events import Stride
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.hybrid.stride_variational import stride_sensitivity
from hopper_pin.hybrid.strides import NoDerivative
from hopper_pin.model.body import Body, X, Z
from hopper_pin.model.layout import parse_state


@dataclass(frozen=True)
class BodySection:
    """The coordinates of one section of a body: the section, the contact mode it starts in
    (``mode``; empty on the apex) and the full-state indices it keeps."""

    body: Body
    section: Section
    mode: frozenset[str]

    def __post_init__(self) -> None:
        if self.section.kind == "apex" and self.mode:
            raise InputError("--stance: the apex is in a flight; no foot is on the ground there")
        if self.section.foot is not None and self.section.foot not in self.mode:
            raise InputError(f"--stance: the section foot {self.section.foot!r} must be on the ground there")

    @cached_property
    def index(self) -> tuple[int, ...]:
        n = self.body.nq
        held = set(self.body.held(self.mode))
        q = [i for i in range(n) if i != X and i not in held]
        v = [n + i for i in range(n) if i not in held and not (self.section.kind == "apex" and i == Z)]
        return tuple(q + v)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.body.names[i] for i in self.index)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(self.body.state_units[i] for i in self.index)

    @property
    def size(self) -> int:
        return len(self.index)

    def position(self, name: str) -> int:
        """The position of ``name`` in the section state; InputError naming the valid ones."""
        if name not in self.names:
            raise InputError(f"unknown section coordinate {name!r}; expected one of {', '.join(self.names)}")
        return self.names.index(name)

    def parse(self, text: str, what: str = "--guess") -> np.ndarray:
        """``"z,...": the section state in :attr:`names` order; InputError naming ``what`` otherwise."""
        return parse_state(text, self.names, what)

    def reduce(self, y: np.ndarray) -> np.ndarray:
        return np.asarray(y, dtype=float)[list(self.index)].copy()


class StrideMap:
    """``P(s)``: the stride (or half stride) from the section state ``s`` to the next crossing.

    Parameters
    ----------
    section : BodySection
    symmetry : Symmetry or None
        The relabeling after a half stride; None for the full stride.
    contact : str
        ``unilateral`` (a stance foot that an impact would pull leaves) or ``bilateral``.
    rtol, atol : float
        The integrator's tolerances (DOP853).
    record : bool
        Whether the strides keep their dense output (``Stride.pieces``).
    backend : str, optional
        ``python``, ``compiled`` or ``auto`` (None: compiled where the core imports,
        ``engine/compiled_strides.py``).
    """

    def __init__(self, section: BodySection, *, symmetry: Symmetry | None = None, contact: str = "unilateral",
                 rtol: float = 1e-10, atol: float = 1e-12, record: bool = False,
                 backend: str | None = None) -> None:  # fmt: skip
        self.section, self.body, self.symmetry = section, section.body, symmetry
        options = {"symmetry": symmetry, "contact": contact, "rtol": rtol, "atol": atol}
        self.walk_class = stride_walk(backend)
        self.walk = self.walk_class(section.body, section.section, record=record, **options)
        self.dyn = self.walk.dyn
        self.calls = 0
        self._options = options
        self._recorder = self.walk if record else None
        self.jacobian_issue = ""
        """Why the last :meth:`jacobian` gave None ("" where it gave a matrix)."""

    def start(self, s: np.ndarray, x: float = 0.0) -> np.ndarray:
        """The full state on the section from the section state ``s`` (the projection above)."""
        sec, body = self.section, self.body
        y = np.zeros(2 * body.nq)
        y[list(sec.index)] = s
        y[X] = x
        y = self.dyn.hold(y, sec.mode)
        if sec.section.foot is not None:
            k = body.foot_names.index(sec.section.foot)
            y[Z] -= self.walk.height(y, k)
            y = self.dyn.impact(y, self.dyn.ordered(sec.mode))[0]
        return y

    def stride(self, s: np.ndarray, x: float = 0.0) -> Stride:
        """The walk from ``s`` (no relabeling)."""
        self.calls += 1
        return self.walk.run(self.start(s, x), self.section.mode)

    def end_state(self, stride: Stride) -> np.ndarray | None:
        """The section state the stride ends at (relabeled), or None where it fell or ended in
        another contact mode than the section's."""
        if stride.fall is not None:
            return None
        y, mode = stride.y1, stride.mode1
        if self.symmetry is not None:
            y, mode = self.symmetry.state(y), self.symmetry.mode(mode)
        if mode != self.section.mode:
            return None
        return self.section.reduce(y)

    def __call__(self, s: np.ndarray) -> np.ndarray | None:
        return self.end_state(self.stride(np.asarray(s, dtype=float)))

    @property
    def derivatives(self) -> ContactDerivatives:
        """The exact derivatives of the body's modes, resets and guards (the walk's)."""
        return self.walk.derivatives

    def start_jacobian(self, s: np.ndarray) -> np.ndarray:
        """``d start(s) / ds`` (2n, section size) of :meth:`start`."""
        sec, der = self.section, self.derivatives
        y = np.zeros(2 * self.body.nq)
        y[list(sec.index)] = s
        D = np.zeros((len(y), sec.size))
        D[list(sec.index), np.arange(sec.size)] = 1.0
        D = der.hold_jacobian(y, sec.mode) @ D
        y = self.dyn.hold(y, sec.mode)
        if sec.section.foot is not None:
            shift = np.eye(len(y))
            shift[Z] -= der.height_gradient(y, sec.section.foot)
            y[Z] -= self.walk.height(y, self.body.foot_names.index(sec.section.foot))
            D = der.impact_jacobian(y, self.dyn.ordered(sec.mode)) @ shift @ D
        return D

    def end_jacobian(self) -> np.ndarray:
        """``d end_state / d y1`` (section size, 2n): the relabeling and the section's coordinates."""
        size = 2 * self.body.nq
        out = np.eye(size)
        if self.symmetry is not None:
            out = np.vstack([self.symmetry.state(row) for row in out.T]).T
        return out[list(self.section.index)]

    def jacobian(self, s: np.ndarray) -> np.ndarray | None:
        """The map's exact Jacobian ``DP`` at ``s`` (section size squared): the variational
        equations along the stride with the saltation matrices of its events; None where the
        stride falls or ends in another contact mode than the section's, or the map has no
        derivative there (:attr:`jacobian_issue` says which). Costs one recorded stride and its
        variational equations (tolerances the map's)."""
        s = np.asarray(s, dtype=float)
        if self._recorder is None:
            self._recorder = self.walk_class(self.body, self.section.section, record=True, **self._options)
        self.calls += 1
        stride = self._recorder.run(self.start(s), self.section.mode)
        if self.end_state(stride) is None:
            self.jacobian_issue = "the stride falls or ends with other feet down than the section's"
            return None
        try:
            Y = stride_sensitivity(self._recorder, stride, self.start_jacobian(s), rtol=self.walk.rtol,
                                   atol=self.walk.atol)  # fmt: skip
        except NoDerivative as exc:
            self.jacobian_issue = str(exc)
            return None
        self.jacobian_issue = ""
        return self.end_jacobian() @ Y


class ParameterMaps:
    """The stride maps of one section at values of registry ``parameters`` that move together
    (one value for all), kept for the last ``keep`` values; ``options`` are :class:`StrideMap`'s.
    Without parameters, the section's body's own map. :meth:`with_values` gives the map at any
    parameters' values (step-to-step control's inputs, each its own value)."""

    def __init__(
        self, layout: BodySection, parameters: tuple[str, ...], options: dict, keep: int = 8
    ) -> None:
        self.layout, self.parameters, self.options, self.keep = layout, parameters, options, keep
        self.maps: dict[tuple[tuple[str, float], ...], StrideMap] = {}
        self.base = None if parameters else StrideMap(layout, **options)

    def at(self, value: float | None) -> StrideMap | None:
        """The map at ``value`` (the parameters' unit; None without parameters); None where the
        body refuses the value."""
        if self.base is not None:
            return self.base
        return self.with_values(dict.fromkeys(self.parameters, float(value)))

    def with_values(self, values: Mapping[str, float]) -> StrideMap | None:
        """The map of the section's body with the registry parameters ``values`` (name -> value,
        each in its own unit: rad for an attack angle, N/m for a linear stiffness, ...); None
        where the body refuses them. Kept as :meth:`at`'s are."""
        key = tuple(sorted((name, float(v)) for name, v in values.items()))
        if key not in self.maps:
            if len(self.maps) >= self.keep:
                self.maps.clear()
            try:
                body = self.layout.body.with_parameters({name: repr(v) for name, v in key})
            except HopperModelError:
                return None
            self.maps[key] = StrideMap(
                BodySection(body, self.layout.section, self.layout.mode), **self.options
            )
        return self.maps[key]

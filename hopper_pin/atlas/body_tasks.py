"""A body's atlas: every gait of a body with several feet over a grid of two or three parameters.

A body's slice (``slices.py`` has the algorithm) is the branch problem of its stride map in the
first axis (:class:`~hopper_pin.continuation.BodyBranch`: a numeric registry parameter, or several
joined by commas that move together), on one section with one set of feet down there, one
symmetry and one set of held coordinates for the whole atlas. There is no scan for a body: the
search at a grid value is :func:`~hopper_pin.gaits.find_body_gait` from the atlas's start (the
file's stored start, or the one given) and from the fixed points of the slice's nearest cells
that hold any; a value where none converges to a cycle is an empty cell. The special points are
those of a body's branch (LP, PD, NS, BP, SC, EP) and ``FS``, the first point after a change of
the footfall sequence. A task carries the body's parsed file (plain URDF text and its elements),
its overrides and the search as plain data, never a built model. Parameters in their registry
units, section coordinates in m, rad, m/s and rad/s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hopper_pin._version import __version__
from hopper_pin.atlas.grid import AtlasGrid, AtlasSettings
from hopper_pin.atlas.slices import SliceTask
from hopper_pin.continuation import BodyBranch, Branch, BranchPoint, body_branch_rows, label_footfall_changes
from hopper_pin.errors import HopperModelError, InputError
from hopper_pin.gaits.body_gaits import find_body_gait
from hopper_pin.gaits.body_starts import SearchStart
from hopper_pin.hybrid.sections import Section, Symmetry
from hopper_pin.maps.stride_map import BodySection
from hopper_pin.model.body import Body, body_from_description
from hopper_pin.model.files import Description
from hopper_pin.settings import BODY_MAX_MISMATCH, NewtonOptions

HOPPER_SETTINGS = ("scan", "scan_candidates", "max_speed_mismatch")
"""``AtlasSettings`` fields that only a hopper's search uses (left out of a body's meta)."""


def axis_parameters(name: str) -> tuple[str, ...]:
    """The registry parameters of an axis ``name`` (several joined by commas move together)."""
    return tuple(p.strip() for p in name.split(","))


@dataclass(frozen=True)
class BodyAtlasSpec:
    """What a body's slices are built from, as plain data: the parsed robot file (``description``:
    its plain URDF text and elements; no xacro runs again) and the overrides, then the search:
    the section, the feet down there (``mode``), the symmetry (None: the full stride), the held
    section coordinates (``fix``: name -> value in the coordinate's unit, or ``energy`` in J), the
    start (the section state, in the order of the section's coordinates) and the contact model."""

    description: Description = field(repr=False)
    overrides: tuple[tuple[str, str], ...]
    section: str
    mode: tuple[str, ...]
    symmetry: str | None
    fix: tuple[tuple[str, float], ...]
    guess: tuple[float, ...]
    contact: str = "unilateral"

    @classmethod
    def of(cls, body: Body, start: SearchStart, contact: str = "unilateral") -> BodyAtlasSpec:
        """The spec of ``body`` (its file and overrides) searched from ``start``."""
        return cls(
            body.description, body.overrides, start.section, tuple(sorted(start.mode)), start.symmetry,
            tuple(sorted((k, float(v)) for k, v in start.fix.items())), tuple(float(v) for v in start.guess),
            contact,
        )  # fmt: skip

    @property
    def sha256(self) -> str:
        """The robot file's SHA-256."""
        return self.description.sha256

    def load(self, values: Mapping[str, float] | None = None) -> Body:
        """The body, with the axis values ``values`` (axis name -> value) set on top of the overrides."""
        body = body_from_description(self.description, dict(self.overrides))
        params = {p: repr(float(v)) for name, v in (values or {}).items() for p in axis_parameters(name)}
        return body.with_parameters(params) if params else body

    @property
    def search(self) -> dict:
        """The search as JSON: the section, the feet down there, the symmetry, the held
        coordinates, the start and the contact model."""
        return {
            "section": self.section,
            "feet_down": list(self.mode),
            "symmetry": self.symmetry,
            "fixed": dict(self.fix),
            "guess": list(self.guess),
            "contact": self.contact,
        }

    def check(self, grid: AtlasGrid) -> None:
        """InputError naming the axis unless every axis names numeric registry parameters of the
        body (each parameter once in the grid), the first axis's parameters have one value (it is
        continued from there), the body takes each axis's end values and the symmetry still maps
        the body onto itself there."""
        body = self.load()
        numeric = [n for n, v in body.values.items() if not isinstance(v, str)]
        seen: set[str] = set()
        for k, a in enumerate(grid.axes):
            parts = axis_parameters(a.name)
            for p in parts:
                if p not in numeric:
                    hint = " (a body's speed is a section coordinate: --fix xdot=V)" if p == "speed" else ""
                    raise InputError(
                        f"--grid {a.name}: {p!r} is no numeric parameter of {body.source}{hint}; expected one or "
                        f"several joined by commas (they move together) of {', '.join(numeric)}"
                    )
                if p in seen:
                    raise InputError(f"--grid {a.name}: each parameter once in the grid, {p} is twice")
                seen.add(p)
            own = {body.value(p) for p in parts}
            if k == 0 and len(own) != 1:
                raise InputError(
                    f"--grid {a.name}: the first axis is continued and its parameters move together, but "
                    f"they differ here ({', '.join(f'{p} = {body.value(p):g}' for p in parts)}); give them one value with --set"
                )
            for v in (a.start, a.stop):
                self._check_value(body, a.name, v)

    def _check_value(self, body: Body, name: str, value: float) -> None:
        try:
            at = body.with_parameters(dict.fromkeys(axis_parameters(name), repr(float(value))))
        except HopperModelError as exc:
            raise InputError(f"--grid {name}: the body refuses {value:g} ({exc})") from None
        if self.symmetry is not None:
            try:
                Symmetry.parse(self.symmetry, at, f"--grid {name}={value:g}")
            except InputError as exc:
                raise InputError(
                    f"{exc}; give --symmetry none, or move the paired legs' parameters together (A,B=...)"
                ) from None


@dataclass(frozen=True)
class BodyAtlasTask(SliceTask):
    """One slice of a body's atlas: the body and its search, the grid, the settings and the
    task's index."""

    spec: BodyAtlasSpec
    grid: AtlasGrid
    settings: AtlasSettings
    index: int

    def slice_problem(self) -> BodySlice:
        """The slice's body (the other axes' values set) and its branch problem in the first axis."""
        s, spec, name = self.settings, self.spec, self.grid.axes[0].name
        body = spec.load(self.grid.others(self.index))
        problem = BodyBranch(body, name, spec.section, frozenset(spec.mode), spec.symmetry, dict(spec.fix),
                             contact=spec.contact, rtol=s.rtol, atol=s.atol, backend=s.backend)  # fmt: skip
        return BodySlice(problem, float(body.value(axis_parameters(name)[0])), spec, s)


@dataclass(frozen=True)
class BodySlice:
    """A body's :class:`~hopper_pin.atlas.slices.SliceProblem`: its branch problem in the first
    axis and the body's own value of that axis ``home`` (the parameter's unit)."""

    problem: BodyBranch
    home: float
    spec: BodyAtlasSpec
    settings: AtlasSettings

    def search(self, value: float, nearby: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The gaits ``find_body_gait`` finds at the first axis's ``value`` from the atlas's start
        and from ``nearby`` points (their section states), those that are cycles, as ``(z, value)``."""
        s, problem = self.settings, self.problem
        P = problem.stride_map(value)
        if P is None:
            return []
        found = []
        for start in [np.array(self.spec.guess), *(problem.state(u) for u in nearby)]:
            gait = find_body_gait(
                P.body, start, section=problem.section, mode=problem.mode, fix=dict(self.spec.fix),
                symmetry=problem.symmetry, contact=self.spec.contact, rtol=s.rtol, atol=s.atol,
                newton=NewtonOptions(tol=s.tol, max_iter=s.max_iter), monodromy=False, backend=s.backend,
            )  # fmt: skip
            if gait.success:
                found.append(np.append(gait.x[problem.equations.unknown], value))
        return found

    def labelled(self, branch: Branch) -> Branch:
        """The branch with ``FS`` where the footfall sequence changes."""
        return label_footfall_changes(self.problem, branch)

    def row(self, point: BranchPoint) -> dict:
        """The point's row of ``body_branch_rows`` and the map's period (s; the half stride's
        with a symmetry)."""
        (row,) = body_branch_rows(self.problem, Branch([point]))
        _, stride = self.problem.stride_at(point.u)
        row["period"] = float("nan") if stride is None or stride.fall is not None else float(stride.period)
        return row


def body_atlas_meta(spec: BodyAtlasSpec, grid: AtlasGrid, settings: AtlasSettings) -> dict:
    """What a body's atlas store keeps beside its rows: ``kind: "body"``, the version, the robot
    (its file embedded), the search (section, feet down, symmetry, held coordinates, start, contact
    model), the grid, the settings, the parameters' and axes' units and the section's coordinates
    with their units."""
    body = spec.load()
    layout = BodySection(body, Section.parse(spec.section, body), frozenset(spec.mode))
    units = {n: p.unit for n, p in body.parameters.items()}
    units |= {a.name: units.get(axis_parameters(a.name)[0], "") for a in grid.axes}
    out = {k: v for k, v in settings.to_json().items() if k not in HOPPER_SETTINGS}
    return {
        "version": __version__,
        "kind": "body",
        "model": body.name,
        "source": body.source,
        "robot": body.spec,
        **spec.search,
        "max_mismatch": BODY_MAX_MISMATCH,
        "grid": grid.to_json(),
        "settings": out,
        "units": units,
        "coordinates": dict(zip(layout.names, layout.units)),
    }

"""A checked hopper: robot file -> Pinocchio model, springs, foot, state layout and parameters.

The base is three joints (prismatic x, prismatic z, revolute pitch), written in any valid way
(axis signs, origins, fixed joints, names), whose coordinates must come out as ``x`` forward,
``z`` up (the pitch joint's origin) and ``theta`` counter-clockwise in the x-z view. Below the
trunk a serial chain of revolute and prismatic joints moving in the x-z plane carries one foot.
Joints that move no mass or inertia are held at their spring's rest in flight (``layout.py``).

Parameters (``registry.py``) are applied to a copy of the Pinocchio model in place (link
inertias, joint placements, springs, foot radius, gravity): the XML is parsed once per file
(``assembly.py`` builds the model, ``checks.py`` checks it). :class:`HopperSpec` is the frozen,
hashable, picklable recipe that rebuilds a hopper from its embedded URDF.
Lengths in m, masses in kg, inertias in kg m^2, angles in rad.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from hopper_pin.errors import HopperModelError
from hopper_pin.model import files, registry
from hopper_pin.model.assembly import (
    FileModel,
    apply_parameters,
    file_model,
    parameter_values,
    resolve_overrides,
    stored_guess,
    unknown_parameter,
)
from hopper_pin.model.checks import (
    PRISMATIC,
    check_flight_and_stance,
    check_masses,
    check_names,
    check_rest_leg,
    held_joints,
)
from hopper_pin.model.files import Description
from hopper_pin.model.layout import BASE_NAMES, StateLayout
from hopper_pin.model.springs import Spring


@dataclass(frozen=True)
class Foot:
    """The contact: ``centre_frame`` is the sphere's centre, ``contact_frame`` the body-fixed point
    pinned in stance (``radius`` from the centre along the foot's axis); ``joint`` moves them."""

    link: str
    centre_frame: int
    contact_frame: int
    radius: float
    joint: int


@dataclass(frozen=True)
class Hopper:
    """A loaded hopper: Pinocchio model and data, springs, foot, state layout and parameters.

    ``model`` is fixed after loading; ``data`` is this object's own buffer (Pinocchio style), so
    one ``Hopper`` must not be shared between threads. ``values`` holds every registry parameter
    (SI units) under its name and aliases; ``overrides`` what was changed from the file.
    """

    name: str
    source: str
    model: pin.Model
    data: pin.Data
    layout: StateLayout
    springs: tuple[Spring, ...]
    foot: Foot
    joint_names: tuple[str, ...]
    trunk_link: str
    values: Mapping[str, float | str]
    overrides: tuple[tuple[str, str], ...]
    guess: np.ndarray | None
    rest_configuration: np.ndarray
    """``q`` with ``theta = 0``, sprung joints at rest, other chain joints at 0."""
    rest_leg_length: float
    """Hip to foot-centre distance at the rest configuration, m (``l0`` for the paper's models)."""
    standing_height: float
    """Base height ``z`` at which the foot sphere touches the ground at the rest configuration, m
    (``d + l0 + r`` for the paper's models)."""
    q_units: tuple[str, ...]

    @property
    def state_units(self) -> tuple[str, ...]:
        """Unit of each entry of the full state ``[q, v]`` (m, rad, m/s, rad/s)."""
        return self.q_units + tuple(u + "/s" for u in self.q_units)

    """Unit of each coordinate: ``m`` (prismatic) or ``rad`` (revolute)."""
    _base: FileModel = field(repr=False, compare=False)

    @property
    def description(self) -> Description:
        return self._base.description

    @property
    def urdf(self) -> str:
        """The robot file's URDF text (after xacro, before parameter overrides)."""
        return self._base.description.urdf

    @property
    def registry(self) -> Mapping[str, registry.Parameter]:
        return self._base.registry

    @property
    def hip_joint(self) -> int:
        """Pinocchio id of the first joint below the trunk (the hip)."""
        return 4

    @property
    def gravity(self) -> float:
        return float(self.values["gravity"])

    @property
    def total_mass(self) -> float:
        """The sum of the bodies' masses, kg."""
        return float(pin.computeTotalMass(self.model))

    @property
    def units(self) -> dict[str, str]:
        """Unit of every parameter in ``values`` (stiffness units follow the spring law)."""
        out = {}
        for name in self.values:
            p = self.registry[name]
            unit = p.unit
            if p.field == "stiffness":
                rest_unit = self.q_units[self.spring(p.target).index]
                unit = registry.stiffness_unit(self.spring(p.target).law.name, rest_unit)
            elif p.field == "rest":
                unit = self.q_units[self.spring(p.target).index]
            out[name] = unit
        return out

    def value(self, name: str) -> float | str:
        """A parameter's value by registry name; HopperModelError naming the known ones otherwise."""
        if name not in self.values:
            raise HopperModelError(unknown_parameter(name, self.registry))
        return self.values[name]

    def spring(self, joint: str) -> Spring:
        """The spring on ``joint``; KeyError if it has none."""
        for s in self.springs:
            if s.joint == joint:
                return s
        raise KeyError(f"no spring on joint {joint!r}")

    def with_parameters(self, overrides: Mapping[str, object]) -> Hopper:
        """A new hopper from the same robot file with further parameter overrides (no XML parse)."""
        merged = dict(self.overrides)
        merged.update({k: str(v) for k, v in overrides.items()})
        return _assemble(self._base, merged)

    def rest_changes(
        self, overrides: Mapping[str, object], data: pin.Data | None = None
    ) -> dict[str, float] | None:
        """The spring rests (joint -> m or rad) that ``overrides`` set, checked as
        :meth:`with_parameters` checks the values and the rest leg (on ``data``, default a new
        ``Data`` of this model); None when an override is not a spring's rest. For changing rests
        fast (a controller's inputs, ``engine/compiled.py``): the joints held in flight are this hopper's,
        and the mass matrix's regularity is not checked again at the new rest configuration."""
        values = resolve_overrides(self._base.registry, {k: str(v) for k, v in overrides.items()})
        if any(fld != "rest" for fld, _ in values):
            return None
        rest_q = self.rest_configuration.copy()
        for (_, joint), x in values.items():
            rest_q[self.spring(joint).index] = float(x)
        data = self.model.createData() if data is None else data
        check_rest_leg(self.model, data, self.foot.centre_frame, self.foot.radius, rest_q, self.source)
        return {joint: float(x) for (_, joint), x in values.items()}

    @property
    def spec(self) -> HopperSpec:
        """The :class:`HopperSpec` that rebuilds this hopper."""
        d = self.description
        return HopperSpec(d.sha256, d.urdf, d.name, d.source, tuple(sorted(self.overrides)))


@dataclass(frozen=True)
class HopperSpec:
    """A frozen, hashable, picklable recipe for a hopper: robot file identity (``sha256`` of
    ``urdf``), names, and ``overrides`` as (name, value) pairs.

    It carries the robot file's plain URDF text (after xacro) with its SHA-256, the file's name and
    source for reports, and the parameter overrides. Equality and hashing use the hash, not the
    text. ``load()`` never runs xacro, so a spec from a result file or another process is safe to
    build. This is what caches, result files and worker processes receive.
    """

    sha256: str
    urdf: str = field(compare=False, repr=False)
    name: str = "hopper"
    source: str = "<urdf>"
    overrides: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if hashlib.sha256(self.urdf.encode()).hexdigest() != self.sha256:
            raise HopperModelError(
                f"{self.source}: robot description does not match its sha256 {self.sha256[:12]}..."
            )

    def load(self) -> Hopper:
        """Build the :class:`Hopper` (parses the URDF; no xacro)."""
        return from_urdf(self.urdf, self.source, self.name, dict(self.overrides))

    def with_overrides(self, overrides: dict[str, object]) -> HopperSpec:
        merged = dict(self.overrides)
        merged.update({k: str(v) for k, v in overrides.items()})
        return HopperSpec(self.sha256, self.urdf, self.name, self.source, tuple(sorted(merged.items())))

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "source": self.source,
            "sha256": self.sha256,
            "overrides": dict(self.overrides),
            "urdf": self.urdf,
        }

    @classmethod
    def from_json(cls, data: dict) -> HopperSpec:
        try:
            overrides = tuple(sorted((str(k), str(v)) for k, v in dict(data.get("overrides", {})).items()))
            return cls(
                str(data["sha256"]),
                str(data["urdf"]),
                str(data.get("name", "hopper")),
                str(data.get("source", "<urdf>")),
                overrides,
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise HopperModelError(
                f"robot description in result file: missing or malformed ({exc})"
            ) from None


def load(
    name_or_path: str | os.PathLike,
    overrides: Mapping[str, object] | None = None,
    xacro_args: Mapping[str, str] | Sequence[str] | None = None,
) -> Hopper:
    """Load a hopper by model name (``"utcs"``), ``.urdf`` path or ``.urdf.xacro`` path.

    ``overrides`` maps registry names (e.g. ``"hip.stiffness"``) to values; ``xacro_args`` are
    xacro arguments, as a mapping or as ``"key:=value"`` strings (xacro runs code from the file).
    Raises :class:`HopperModelError` with a one-line message naming the file and element.
    """
    return from_description(files.read(name_or_path, xacro_args), overrides)


def from_description(desc: Description, overrides: Mapping[str, object] | None = None) -> Hopper:
    """A hopper from a parsed description (plain URDF text: no xacro runs)."""
    return _assemble(file_model(desc), {k: str(v) for k, v in (overrides or {}).items()})


def from_urdf(text: str, source: str = "<urdf>", name: str = "hopper", overrides=None) -> Hopper:
    """A hopper from URDF text with hopper elements (never runs xacro)."""
    return from_description(files.parse(text, source, name), overrides)


def _assemble(base: FileModel, overrides: Mapping[str, str]) -> Hopper:
    desc, source = base.description, base.description.source
    values = resolve_overrides(base.registry, overrides)
    applied = apply_parameters(base, values)
    model = applied.model
    names = tuple(model.names[1:])
    q_names = BASE_NAMES + tuple(desc.symbols.get(n, n) for n in names[3:])
    check_names(q_names, names, source)

    rest_q = np.zeros(model.nq)
    for s in applied.springs:
        rest_q[s.index] = s.rest
    data = model.createData()
    held = held_joints(model, data, rest_q)
    sprung = {s.index: s for s in applied.springs}
    for i in held:
        if i not in sprung:
            raise HopperModelError(
                f"{source}: joint {names[i]!r} moves no mass or inertia and has no spring; give it a "
                "<hopper:spring> (it is then held at the spring's rest in flight) or mass below it"
            )
    layout = StateLayout(q_names, tuple(held), tuple(sprung[i].rest for i in held))
    trunk_link = _child(desc, names[2])
    check_masses(model, names, trunk_link, source)
    check_flight_and_stance(model, data, layout, base.contact_frame, rest_q, names, source)

    rest_leg = check_rest_leg(model, data, base.centre_frame, applied.radius, rest_q, source)

    all_values = parameter_values(base, applied)
    fid = base.body[desc.foot.link][0]
    return Hopper(
        name=desc.name,
        source=source,
        model=model,
        data=data,
        layout=layout,
        springs=applied.springs,
        foot=Foot(desc.foot.link, base.centre_frame, base.contact_frame, applied.radius, fid),
        joint_names=names,
        trunk_link=trunk_link,
        values=MappingProxyType(all_values),
        overrides=tuple(overrides.items()),
        guess=stored_guess(desc, layout, all_values),
        rest_configuration=rest_q,
        rest_leg_length=rest_leg,
        standing_height=float(applied.radius - data.oMf[base.centre_frame].translation[2]),
        q_units=tuple(
            "m" if model.joints[j].shortname() in PRISMATIC else "rad" for j in range(1, model.njoints)
        ),
        _base=base,
    )


def _child(desc: Description, joint: str) -> str:
    return next(j.child for j in desc.joints if j.name == joint)

"""A checked body with several feet: robot file -> Pinocchio model, feet, held legs and parameters.

The base is prismatic x and prismatic z, and a revolute pitch joint where the z joint's child
link is massless (its one child joint is the pitch, whose child is the trunk); where the z
joint's child carries mass, the body is a point mass or a rigid body that cannot pitch (the
SLIP models, the compass gait). Below the base a kinematic tree (branches allowed) of revolute
and prismatic joints in the x-z plane carries any number of named feet
(``<hopper:foot name=...>``, a point or a sphere on any link, the base's included).

Coordinates that move no mass and no inertia (a zero column of the mass matrix: a massless leg)
are *held* while no foot below them is on the ground: at their spring's rest, or, for the
revolute joint of a ``<hopper:attack>``, at the angle that keeps the line from that joint to the
foot's centre at the attack angle to the downward vertical. On a slope (``ground.slope``,
rad, positive descending in +x) the coordinates are the ground's: ``x`` along it, ``z`` normal to
it, and gravity turns by the slope in that frame. Lengths in m, masses in kg, angles in rad.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from hopper_pin.errors import HopperModelError
from hopper_pin.model import files, registry, springs
from hopper_pin.model.assembly import (
    apply_inertias,
    apply_origins,
    guess_holds,
    resolve_overrides,
    unknown_parameter,
)
from hopper_pin.model.checks import PRISMATIC, REVOLUTE, check_base_and_plane, check_names, held_joints
from hopper_pin.model.elements import FootSpec, GroundSpec, GuessSpec
from hopper_pin.model.files import Description
from hopper_pin.model.springs import Spring

X, Z, THETA = 0, 1, 2
ROTATION_AXIS = 4
"""The row of a world-aligned spatial velocity that is the rotation about y (-1: counter-clockwise
in the x-z view)."""


@dataclass(frozen=True)
class BodyFoot:
    """One foot: its sphere's centre frame and the pinned contact frame (``radius`` from the
    centre along the foot's axis), the coordinates on its path from the base (``chain``), and how
    its massless leg is held in flight (``attack_joint``, a coordinate index, held at
    ``attack`` rad; None: held at the springs' rest)."""

    name: str
    link: str
    centre_frame: int
    contact_frame: int
    radius: float
    joint: int
    """Pinocchio id of the joint that moves the foot's link."""
    touchdown: str
    """When its touchdown counts: ``down``, ``ahead`` or ``alternate`` (``elements.FootSpec``)."""
    chain: tuple[int, ...]
    attack_joint: int | None = None
    attack: float = 0.0


@dataclass(frozen=True)
class Body:
    """A loaded body with several feet: Pinocchio model and data, feet, springs, held coordinates.

    ``model`` is fixed after loading (gravity already turned by the slope); ``data`` is this
    object's own buffer. ``values`` holds every registry parameter (SI units) by name.
    """

    name: str
    source: str
    model: pin.Model
    data: pin.Data
    q_names: tuple[str, ...]
    q_units: tuple[str, ...]
    n_base: int
    """2 (x, z) or 3 (x, z, theta)."""
    feet: tuple[BodyFoot, ...]
    springs: tuple[Spring, ...]
    massless: tuple[int, ...]
    """Coordinates that move no mass and no inertia (held while no foot below them is down)."""
    rest: Mapping[int, float]
    """Rest position of every massless coordinate held at its spring's rest (m or rad)."""
    angle_rows: Mapping[int, np.ndarray]
    """Per attack joint: the row ``w`` with ``w . v`` the rate of the leg's world angle (rad/s)."""
    slope: float
    gravity: float
    values: Mapping[str, float | str]
    overrides: tuple[tuple[str, str], ...]
    description: Description = field(repr=False, compare=False)
    parameters: Mapping[str, registry.Parameter] = field(repr=False, compare=False)

    @property
    def nq(self) -> int:
        return len(self.q_names)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the full state ``[q, v]`` (2n,): the coordinates, then the rates (``...dot``)."""
        return self.q_names + tuple(n + "dot" for n in self.q_names)

    @property
    def state_units(self) -> tuple[str, ...]:
        return self.q_units + tuple(u + "/s" for u in self.q_units)

    @property
    def urdf(self) -> str:
        return self.description.urdf

    @property
    def foot_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.feet)

    def foot(self, name: str) -> BodyFoot:
        """The foot ``name``; HopperModelError naming the feet otherwise."""
        for f in self.feet:
            if f.name == name:
                return f
        raise HopperModelError(f"{self.source}: no foot {name!r}; the feet are {', '.join(self.foot_names)}")

    def held(self, mode: frozenset[str]) -> tuple[int, ...]:
        """The massless coordinates held in ``mode`` (the feet on the ground): those that no
        stance foot's path from the base passes through."""
        carried = {i for f in self.feet if f.name in mode for i in f.chain}
        return tuple(i for i in self.massless if i not in carried)

    def value(self, name: str) -> float | str:
        if name not in self.values:
            raise HopperModelError(unknown_parameter(name, self.parameters))
        return self.values[name]

    @property
    def rest_configuration(self) -> np.ndarray:
        """The coordinates (n,) with every sprung joint at its spring's rest, the others at 0 (m, rad)."""
        q = np.zeros(self.nq)
        for s in self.springs:
            q[s.index] = s.rest
        return q

    def stored_guess(self, section: str | None = None) -> GuessSpec | None:
        """The file's first ``<hopper:guess>`` whose parameter conditions hold, on ``section``
        where one is given (None: none)."""
        return next(
            (
                g
                for g in self.description.guesses
                if guess_holds(g, self.values, self.source) and section in (None, g.section or "apex")
            ),
            None,
        )

    @property
    def spec(self) -> dict:
        """The robot as result files carry it: names, the file's URDF text, its SHA-256 and the
        overrides."""
        d = self.description
        return {
            "name": d.name,
            "source": d.source,
            "sha256": d.sha256,
            "overrides": dict(self.overrides),
            "urdf": d.urdf,
        }

    def with_parameters(self, overrides: Mapping[str, object]) -> Body:
        """A new body from the same robot file with further parameter overrides."""
        merged = dict(self.overrides)
        merged.update({k: str(v) for k, v in overrides.items()})
        return body_from_description(self.description, merged)


def load_body(name_or_path: str | os.PathLike, overrides: Mapping[str, object] | None = None,
              xacro_args: Mapping[str, str] | Sequence[str] | None = None) -> Body:  # fmt: skip
    """Load a body with several feet from a ``.urdf`` or ``.urdf.xacro`` path.

    ``overrides`` maps registry names (``"left.attack"``, ``"ground.slope"``, ...) to values.
    Raises :class:`HopperModelError` with a one-line message naming the file and element.
    """
    return body_from_description(files.read(name_or_path, xacro_args), overrides)


def body_from_description(desc: Description, overrides: Mapping[str, object] | None = None) -> Body:
    """A body from a parsed description (plain URDF: no xacro runs)."""
    source = desc.source
    try:
        model = pin.buildModelFromXML(desc.urdf)
    except Exception as exc:
        msg = " ".join(str(exc).split())[:300]
        raise HopperModelError(f"{source}: Pinocchio cannot build a model: {msg}") from None
    for j in desc.joints:
        if j.type not in ("revolute", "prismatic", "fixed"):
            raise HopperModelError(
                f"{source}: joint {j.name!r} type {j.type!r}: expected revolute, prismatic or fixed"
            )
    if model.nq != model.nv or model.njoints - 1 != model.nq:
        raise HopperModelError(f"{source}: every joint must have one coordinate (nq = nv = joints)")
    names = tuple(model.names[1:])
    n_base = _base_size(model, desc, names, source)
    check_base_and_plane(model, names, source, n_base)
    q_names = ("x", "z", "theta")[:n_base] + tuple(desc.symbols.get(n, n) for n in names[n_base:])
    check_names(q_names, names, source) if n_base == 3 else _check_names(q_names, names, source)
    reg = _registry(desc, model, names, n_base)
    values = resolve_overrides(reg, {k: str(v) for k, v in (overrides or {}).items()})
    return _assemble(desc, model, names, q_names, n_base, reg, values, dict(overrides or {}))


def _base_size(model: pin.Model, desc: Description, names: tuple[str, ...], source: str) -> int:
    """3 where the z joint's child is massless and carries the pitch joint, else 2."""
    if model.njoints < 3:
        raise HopperModelError(f"{source}: expected a base of prismatic x and prismatic z joints")
    for jid in (1, 2):
        if model.joints[jid].shortname() not in PRISMATIC:
            raise HopperModelError(f"{source}: base joint {names[jid - 1]!r} must be prismatic (x, then z)")
    if model.inertias[1].mass != 0.0:
        raise HopperModelError(f"{source}: the link after base joint {names[0]!r} must be massless")
    if model.inertias[2].mass > 0.0:
        return 2
    children = [j for j in range(3, model.njoints) if model.parents[j] == 2]
    if len(children) != 1 or model.joints[children[0]].shortname() not in REVOLUTE or children[0] != 3:
        raise HopperModelError(
            f"{source}: the link after base joint {names[1]!r} is massless, so the base needs one revolute pitch "
            "joint there (or give that link the body's mass: a body that cannot pitch)"
        )
    return 3


def _check_names(q_names: tuple[str, ...], names: tuple[str, ...], source: str) -> None:
    for i, n in enumerate(q_names[2:], 2):
        if n in q_names[:i] or n.endswith("dot") or not n.isidentifier():
            raise HopperModelError(
                f"{source}: joint {names[i]!r} gives the coordinate name {n!r}, which is taken or not an identifier "
                "without a 'dot' ending; rename the joint or give it a <hopper:coordinate symbol=...>"
            )


def _registry(desc: Description, model: pin.Model, names: tuple[str, ...], n_base: int) -> dict[str, registry.Parameter]:  # fmt: skip
    sprung = {}
    for s in desc.springs:
        jid = model.getJointId(s.joint) if model.existJointName(s.joint) else 0
        if jid <= n_base:
            raise HopperModelError(
                f'{desc.source}: <hopper:spring joint="{s.joint}">: springs go on the joints below the base'
            )
        sprung[s.joint] = "m" if model.joints[jid].shortname() in PRISMATIC else "rad"
    base_links = {j.child for j in desc.joints if j.name in names[: n_base - 1]}
    roots = {j.parent for j in desc.joints} - {j.child for j in desc.joints}
    links = tuple(lk for lk in desc.links if lk not in base_links and lk not in roots)
    reg = registry.build(links, names[n_base:], sprung, "", "", aliases=False)
    del reg["foot.radius"]
    for f in desc.feet:
        reg[f"{f.name}.radius"] = registry.Parameter(
            f"{f.name}.radius", "radius", f.name, "m", f"radius of foot {f.name}"
        )
    for a in desc.attacks:
        reg[f"{a.foot}.attack"] = registry.Parameter(
            f"{a.foot}.attack", "attack", a.foot, "rad",
            f"angle of attack of foot {a.foot} in flight, from the downward vertical, + foot ahead",
        )  # fmt: skip
    reg["ground.slope"] = registry.Parameter(
        "ground.slope", "slope", "", "rad", "ground slope, + descending in x"
    )
    return reg


def _assemble(desc: Description, file_model: pin.Model, names: tuple[str, ...], q_names: tuple[str, ...],
              n_base: int, reg: Mapping[str, registry.Parameter], values: Mapping, overrides: Mapping) -> Body:  # fmt: skip
    source = desc.source
    model = pin.Model(file_model)
    body_frames: dict[str, tuple[int, pin.SE3]] = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            body_frames[f.name] = (int(f.parentJoint), f.placement.copy())
    holder = _BaseHolder(desc, body_frames)
    links = apply_inertias(model, holder, values)
    origins = apply_origins(model, holder, values)
    ground = desc.ground or GroundSpec()
    slope = float(values.get(("slope", ""), ground.slope))
    gravity = float(values.get(("gravity", ""), ground.gravity))
    model.gravity.linear = gravity * np.array([math.sin(slope), 0.0, -math.cos(slope)])

    spring_list = []
    for s in desc.springs:
        jid = model.getJointId(s.joint)
        law = values.get(("law", s.joint), s.law)
        spring_list.append(Spring(s.joint, springs.law(str(law)), float(values.get(("stiffness", s.joint), s.stiffness)),
                                  float(values.get(("rest", s.joint), s.rest)), jid - 1))  # fmt: skip
    spring_list.sort(key=lambda s: s.index)

    attack_of = {a.foot: a for a in desc.attacks}
    feet = []
    for k, spec in enumerate(desc.feet):
        feet.append(_foot(model, body_frames, spec, k, values, attack_of.get(spec.name), n_base, source))
    rest_q = np.zeros(model.nq)
    for s in spring_list:
        rest_q[s.index] = s.rest
    data = model.createData()
    massless = tuple(held_joints(model, data, rest_q, first=n_base))
    sprung = {s.index: s.rest for s in spring_list}
    attack_joints = {f.attack_joint for f in feet if f.attack_joint is not None}
    for i in massless:
        if i not in sprung and i not in attack_joints:
            raise HopperModelError(
                f"{source}: joint {names[i]!r} moves no mass or inertia and has neither a <hopper:spring> (held at its "
                "rest in flight) nor a <hopper:attack> (held at an angle to the world)"
            )
    for f in feet:
        if f.attack_joint is not None and f.attack_joint not in massless:
            raise HopperModelError(
                f'{source}: <hopper:attack foot="{f.name}">: joint {names[f.attack_joint]!r} moves mass; only a '
                "massless leg can be held at an angle to the world without work"
            )
    _check_contact_sets(model, data, feet, rest_q, source)
    angle_rows = {
        f.attack_joint: _angle_row(model, data, f, rest_q, names, source)
        for f in feet
        if f.attack_joint is not None
    }
    value_map = _values(reg, links, origins, spring_list, feet, slope, gravity)
    q_units = tuple(
        "m" if model.joints[j].shortname() in PRISMATIC else "rad" for j in range(1, model.njoints)
    )
    body = Body(
        name=desc.name, source=source, model=model, data=data, q_names=q_names, q_units=q_units, n_base=n_base,
        feet=tuple(feet), springs=tuple(spring_list), massless=massless,
        rest=MappingProxyType({i: sprung[i] for i in massless if i in sprung and i not in attack_joints}),
        angle_rows=MappingProxyType(angle_rows), slope=slope, gravity=gravity,
        values=MappingProxyType(value_map), overrides=tuple(sorted((k, str(v)) for k, v in overrides.items())),
        description=desc, parameters=MappingProxyType(dict(reg)),
    )  # fmt: skip
    return body


@dataclass(frozen=True)
class _BaseHolder:
    """What ``apply_inertias`` and ``apply_origins`` read of a file model."""

    description: Description
    body: dict[str, tuple[int, pin.SE3]]


def _foot(model: pin.Model, body: Mapping[str, tuple[int, pin.SE3]], spec: FootSpec, k: int,
          values: Mapping, attack, n_base: int, source: str) -> BodyFoot:  # fmt: skip
    jid, placement = body[spec.link]
    radius = float(values.get(("radius", spec.name), spec.radius))
    centre = model.addFrame(pin.Frame(f"{spec.name}_centre", jid, 0, placement * pin.SE3(np.eye(3), np.array(spec.xyz)),
                                      pin.FrameType.OP_FRAME))  # fmt: skip
    offset = np.array(spec.xyz) + radius * np.array(spec.axis)
    contact = model.addFrame(pin.Frame(f"{spec.name}_contact", jid, 0, placement * pin.SE3(np.eye(3), offset),
                                       pin.FrameType.OP_FRAME))  # fmt: skip
    chain, j = [], jid
    while j > 0:
        chain.append(j - 1)
        j = model.parents[j]
    if Z not in chain:
        raise HopperModelError(
            f'{source}: <hopper:foot name="{spec.name}" link="{spec.link}">: the link does not move with the base\'s z '
            "joint, so the foot could never leave the ground; put the foot on a link below the base"
        )
    chain = tuple(sorted(i for i in chain if i >= n_base))
    attack_joint, angle = None, 0.0
    if attack is not None:
        a_id = model.getJointId(attack.joint)
        if a_id - 1 not in chain or model.joints[a_id].shortname() not in REVOLUTE:
            raise HopperModelError(
                f'{source}: <hopper:attack foot="{spec.name}" joint="{attack.joint}">: expected a revolute joint on '
                f"the path from the base to foot {spec.name!r}"
            )
        attack_joint, angle = a_id - 1, float(values.get(("attack", spec.name), attack.angle))
    return BodyFoot(
        spec.name, spec.link, centre, contact, radius, jid, spec.touchdown, chain, attack_joint, angle
    )


def _check_contact_sets(
    model: pin.Model, data: pin.Data, feet: list[BodyFoot], rest_q: np.ndarray, source: str
) -> None:
    """HopperModelError naming the feet of the first pair whose contact constraints are dependent
    (two feet that no motion of the body can move apart, such as two on one rigid link)."""
    q = rest_q + np.resize([0.1, 0.2, 0.3, -0.2, 0.15, -0.1, 0.12, -0.14], model.nq)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    rows = {f.name: pin.getFrameJacobian(model, data, f.contact_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[0:3:2]
            for f in feet}  # fmt: skip
    for i, a in enumerate(feet):
        for b in feet[i + 1 :]:
            s = np.linalg.svd(np.vstack((rows[a.name], rows[b.name])), compute_uv=False)
            if s[-1] <= 1e-9 * s[0]:
                raise HopperModelError(
                    f"{source}: feet {a.name!r} and {b.name!r} are a redundant contact set (their constraints are "
                    "dependent: nothing moves one without the other); put them on links that move apart"
                )


def _angle_row(model: pin.Model, data: pin.Data, foot: BodyFoot, rest_q: np.ndarray, names: tuple[str, ...],
               source: str) -> np.ndarray:  # fmt: skip
    """``w`` with ``w . v`` the counter-clockwise rate of the attack joint's link (rad/s), which is
    the rate of the leg's line where the joints from there to the foot are prismatic along it."""
    jid = foot.attack_joint + 1
    q = np.zeros(model.nq)
    for i in foot.chain:
        if i > foot.attack_joint and (
            model.joints[i + 1].shortname() not in PRISMATIC or not _along(model, data, foot, i, rest_q)
        ):
            raise HopperModelError(
                f'{source}: <hopper:attack foot="{foot.name}" joint="{names[foot.attack_joint]}">: joint {names[i]!r} '
                "between it and the foot must be prismatic along the leg (the line from the joint to the foot)"
            )
    pin.computeJointJacobians(model, data, q)
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return np.round(-J[ROTATION_AXIS], 12)


def _along(model: pin.Model, data: pin.Data, foot: BodyFoot, i: int, rest_q: np.ndarray) -> bool:
    """Whether the prismatic coordinate ``i`` moves the foot's centre along the attack joint's
    line (at the rest configuration ``rest_q``)."""
    q = rest_q.copy()
    q[i] += 0.1
    line = []
    for qi in (rest_q, q):
        pin.framesForwardKinematics(model, data, qi)
        d = data.oMf[foot.centre_frame].translation - data.oMi[foot.attack_joint + 1].translation
        line.append(d[0:3:2] / max(np.linalg.norm(d[0:3:2]), 1e-300))
    return bool(abs(line[0][0] * line[1][1] - line[0][1] * line[1][0]) < 1e-9 and line[0] @ line[1] > 0)


def _values(reg, links, origins, spring_list, feet, slope, gravity) -> dict[str, float | str]:
    out: dict[str, float | str] = {}
    by_foot = {f.name: f for f in feet}
    for name, p in reg.items():
        if p.field in ("mass", "inertia"):
            inertial = links.get(p.target)
            v = 0.0 if inertial is None else (inertial.mass if p.field == "mass" else inertial.inertia[1][1])
        elif p.field in ("x", "z"):
            v = origins[p.target][0 if p.field == "x" else 2]
        elif p.field in ("stiffness", "rest", "law"):
            s = next(s for s in spring_list if s.joint == p.target)
            v = s.law.name if p.field == "law" else getattr(s, p.field)
        elif p.field == "radius":
            v = by_foot[p.target].radius
        elif p.field == "attack":
            v = by_foot[p.target].attack
        elif p.field == "slope":
            v = slope
        elif p.field == "gravity":
            v = gravity
        else:
            continue
        out[name] = v if isinstance(v, str) else float(v) + 0.0
    return out

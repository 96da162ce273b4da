"""A checked hopper: robot file -> Pinocchio model, springs, foot, state layout and parameters.

The base is three joints (prismatic x, prismatic z, revolute pitch), written in any valid way
(axis signs, origins, fixed joints, names), whose coordinates must come out as ``x`` forward,
``z`` up (the pitch joint's origin) and ``theta`` counter-clockwise in the x-z view. Below the
trunk a serial chain of revolute and prismatic joints moving in the x-z plane carries one foot.
Joints that move no mass or inertia are held at their spring's rest in flight (``state.py``).

Parameters (``registry.py``) are applied to a copy of the Pinocchio model in place (link
inertias, joint placements, springs, foot radius, gravity): the XML is parsed once per file.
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
from hopper_pin.model.files import Description, Inertial
from hopper_pin.model.layout import BASE_NAMES, StateLayout
from hopper_pin.model.springs import Spring

DEFAULT_GRAVITY = 9.81
MAX_GRAVITY = 1000.0
REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_BASE_MOTION = (  # world-aligned spatial velocity [linear; angular] of the pitch origin per base rate
    np.array([1.0, 0, 0, 0, 0, 0]),
    np.array([0, 0, 1.0, 0, 0, 0]),
    np.array([0, 0, 0, 0, -1.0, 0]),
)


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
class _Base:
    """What is parsed once per robot file: the description and the model as the file gives it."""

    description: Description
    model: pin.Model
    body: dict[str, tuple[int, pin.SE3]]
    """Link -> (parent joint id, link frame in that joint's frame)."""
    registry: Mapping[str, registry.Parameter]
    centre_frame: int
    contact_frame: int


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
    _base: _Base = field(repr=False, compare=False)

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
            raise HopperModelError(_unknown(name, self.registry))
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
        fast (a controller's inputs, ``compiled.py``): the joints held in flight are this hopper's,
        and the mass matrix's regularity is not checked again at the new rest configuration."""
        values = _resolve(self._base.registry, {k: str(v) for k, v in overrides.items()})
        if any(fld != "rest" for fld, _ in values):
            return None
        rest_q = self.rest_configuration.copy()
        for (_, joint), x in values.items():
            rest_q[self.spring(joint).index] = float(x)
        data = self.model.createData() if data is None else data
        check_rest_leg(self.model, data, self.foot.centre_frame, self.foot.radius, rest_q, self.source)
        return {joint: float(x) for (_, joint), x in values.items()}

    @property
    def spec(self):
        """The :class:`~hopper_pin.model.spec.HopperSpec` that rebuilds this hopper."""
        from hopper_pin.model.spec import HopperSpec

        d = self.description
        return HopperSpec(d.sha256, d.urdf, d.name, d.source, tuple(sorted(self.overrides)))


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
    return _assemble(_base(desc), {k: str(v) for k, v in (overrides or {}).items()})


def from_urdf(text: str, source: str = "<urdf>", name: str = "hopper", overrides=None) -> Hopper:
    """A hopper from URDF text with hopper elements (never runs xacro)."""
    return from_description(files.parse(text, source, name), overrides)


def _unknown(name: str, reg: Mapping[str, registry.Parameter]) -> str:
    return f"unknown parameter {name!r}; expected one of {', '.join(reg)}"


# ---------------------------------------------------------------- parsed once per file


def _base(desc: Description) -> _Base:
    source = desc.source
    for j in desc.joints:
        if j.type not in ("revolute", "prismatic", "fixed"):
            hint = ' (use type="revolute" with a <limit>)' if j.type == "continuous" else ""
            raise HopperModelError(
                f"{source}: joint {j.name!r} type {j.type!r}: expected revolute, prismatic or fixed{hint}"
            )
    try:
        model = pin.buildModelFromXML(desc.urdf)
    except Exception as exc:
        msg = " ".join(str(exc).split())[:300]
        raise HopperModelError(f"{source}: Pinocchio cannot build a model: {msg}") from None
    names = tuple(model.names[1:])
    if model.nq != model.nv or model.njoints - 1 != model.nq:
        raise HopperModelError(f"{source}: every joint must have one coordinate (nq = nv = joints)")
    if len(names) < 4:
        raise HopperModelError(
            f"{source}: {len(names)} moving joint(s); expected the base (prismatic x, prismatic z, revolute pitch) "
            "and at least one joint below the trunk"
        )
    for j in range(2, model.njoints):
        if model.parents[j] != j - 1:
            raise HopperModelError(
                f"{source}: joint {names[j - 1]!r} branches off joint {model.names[model.parents[j]]!r}; "
                "expected one serial chain from the base to the foot"
            )
    body: dict[str, tuple[int, pin.SE3]] = {}
    for f in model.frames:
        if f.type == pin.FrameType.BODY:
            body[f.name] = (int(f.parentJoint), f.placement.copy())
    joint_child = {j.name: j.child for j in desc.joints}
    unknown = [n for n in names if n not in joint_child]
    if unknown:  # Pinocchio read the file differently from the checks
        raise HopperModelError(f"{source}: Pinocchio names a joint {unknown[0]!r} that the file does not")
    trunk = joint_child[names[2]]
    for jid in (1, 2):
        link = joint_child[names[jid - 1]]
        if model.inertias[jid].mass != 0.0:
            raise HopperModelError(
                f"{source}: link {link!r} after base joint {names[jid - 1]!r} has mass {model.inertias[jid].mass}; "
                "expected 0 (the base's dummy links are massless)"
            )
    _check_base_and_plane(model, names, source)

    foot = desc.foot
    fid, placement = body[foot.link]
    if fid < 4:
        raise HopperModelError(
            f'{source}: <hopper:foot link="{foot.link}">: the foot must be on a link below the trunk'
        )
    centre = placement * pin.SE3(np.eye(3), np.array(foot.xyz))
    centre_frame = model.getFrameId(foot.link, pin.FrameType.BODY)
    if any(foot.xyz):
        centre_frame = model.addFrame(
            pin.Frame("foot_centre", fid, centre_frame, centre, pin.FrameType.OP_FRAME)
        )
    contact_frame = model.addFrame(
        pin.Frame(
            "contact",
            fid,
            centre_frame,
            _contact_placement(placement, foot, foot.radius),
            pin.FrameType.OP_FRAME,
        )
    )
    sprung = {}
    for s in desc.springs:
        jid = model.getJointId(s.joint) if model.existJointName(s.joint) else 0
        if jid < 4:
            raise HopperModelError(
                f'{source}: <hopper:spring joint="{s.joint}">: springs go on the moving joints below the trunk'
            )
        sprung[s.joint] = "m" if model.joints[jid].shortname() in PRISMATIC else "rad"
    base_links = {joint_child[names[0]], joint_child[names[1]]}
    roots = {j.parent for j in desc.joints} - {j.child for j in desc.joints}
    links = tuple(lk for lk in desc.links if lk not in base_links and lk not in roots)
    hip_child = joint_child[names[3]]
    reg = registry.build(links, names[3:], sprung, trunk, hip_child)
    return _Base(desc, model, body, MappingProxyType(reg), centre_frame, contact_frame)


def _contact_placement(link_placement: pin.SE3, foot: files.FootSpec, radius: float) -> pin.SE3:
    """Pinned point in the foot joint's frame: ``xyz + radius * axis`` in the link frame."""
    offset = np.array(foot.xyz) + radius * np.array(foot.axis)
    return link_placement * pin.SE3(np.eye(3), offset)


def _sample_configurations(model: pin.Model) -> list[np.ndarray]:
    pattern = np.array([0.1, 0.2, 0.3, -0.2, 0.15, -0.1, 0.12, -0.14, 0.08, 0.11])
    q = np.zeros(model.nq)
    return [q, np.resize(pattern, model.nq)]


def _check_base_and_plane(model: pin.Model, names: tuple[str, ...], source: str) -> None:
    """The base's rates move the pitch origin along +x, +z and turn it about -y (counter-clockwise
    in the x-z view); every other joint moves in the x-z plane."""
    data = model.createData()
    for q in _sample_configurations(model):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getJointJacobian(model, data, 3, _LWA)
        for k, expected in enumerate(_BASE_MOTION):
            got = J[:, k]
            if np.abs(got - expected).max() > 1e-9:
                want = (
                    "moves the trunk along +x",
                    "moves the trunk along +z (up)",
                    "turns the trunk counter-clockwise in the x-z view (about -y)",
                )[k]
                raise HopperModelError(
                    f"{source}: base joint {names[k]!r} must be the {BASE_NAMES[k]} coordinate: positive values "
                    f"{want}; it moves the pitch origin by {np.round(got, 6).tolist()} (linear, angular): "
                    "check its axis sign and <origin rpy>"
                )
        origin = data.oMi[3].translation
        if abs(origin[0] - q[0]) > 1e-9 or abs(origin[2] - q[1]) > 1e-9:
            raise HopperModelError(
                f"{source}: the pitch joint {names[2]!r} sits at x={origin[0]:.6g}, z={origin[2]:.6g} for "
                f"x={q[0]:g}, z={q[1]:g}; expected the base coordinates to be its position (no offsets in the base)"
            )
        for j in range(4, model.njoints):
            col = pin.getJointJacobian(model, data, j, _LWA)[:, j - 1]
            lin, ang = col[:3], col[3:]
            kind = model.joints[j].shortname()
            planar = (
                abs(ang[0]) < 1e-9 and abs(ang[2]) < 1e-9 and np.abs(lin).max() < 1e-9
                if kind in REVOLUTE
                else np.abs(ang).max() < 1e-9 and abs(lin[1]) < 1e-9
            )
            if not planar:
                want = "a revolute axis along y" if kind in REVOLUTE else "a prismatic axis in the x-z plane"
                raise HopperModelError(
                    f"{source}: joint {names[j - 1]!r} moves out of the x-z plane (world motion "
                    f"{np.round(col, 6).tolist()}); expected {want}"
                )


# ---------------------------------------------------------------- per parameter set


def _resolve(
    reg: Mapping[str, registry.Parameter], overrides: Mapping[str, str]
) -> dict[tuple[str, str], object]:
    """(field, target) -> value for every override, checked; aliases go to their targets."""
    out: dict[tuple[str, str], object] = {}
    for name, text in overrides.items():
        if name not in reg:
            raise HopperModelError(_unknown(name, reg))
        p = reg[name]
        where = f"parameter {name}"
        if p.field == "speed":
            raise HopperModelError(f"{where}: the forward speed is a parameter of the section; use --speed")
        if p.field == "law":
            try:
                springs.law(text)
            except ValueError as exc:
                raise HopperModelError(f"{where}: {exc}") from None
            out[(p.field, p.target)] = text
            continue
        x = files.number(
            text,
            where,
            nonneg=p.field in ("mass", "inertia", "stiffness", "radius"),
            positive=p.field == "gravity",
        )
        x *= p.scale
        kind = {"mass": "mass", "inertia": "inertia", "stiffness": "stiffness"}.get(p.field, "length")
        if p.field == "gravity" and x > MAX_GRAVITY:
            raise HopperModelError(f"{where}={x!r}: expected 0 < g <= {MAX_GRAVITY:g}")
        if p.field != "gravity":
            files.bounded(x, kind, where)
        out[(p.field, p.target)] = x
    return out


def _link_inertia(inertial: Inertial | None) -> pin.Inertia:
    if inertial is None:
        return pin.Inertia.Zero()
    R = files.rotation(inertial.rpy)
    return pin.Inertia(inertial.mass, np.array(inertial.xyz), R @ np.array(inertial.inertia) @ R.T)


def _assemble(base: _Base, overrides: Mapping[str, str]) -> Hopper:
    desc, source = base.description, base.description.source
    values = _resolve(base.registry, overrides)
    model = pin.Model(base.model)

    links = dict(desc.links)
    touched: set[int] = set()
    for (fld, target), x in values.items():
        if fld in ("mass", "inertia"):
            old = links[target] or Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), ((0.0,) * 3,) * 3)
            if fld == "mass":
                new = Inertial(float(x), old.xyz, old.rpy, old.inertia)
            else:
                m = [list(r) for r in old.inertia]
                m[1][1] = float(x)
                files.check_inertia(np.array(m), f"parameter {target}.inertia")
                new = Inertial(old.mass, old.xyz, old.rpy, tuple(tuple(r) for r in m))
            links[target] = new
            touched.add(base.body[target][0])
    for jid in touched:
        total = pin.Inertia.Zero()
        for link, (parent, placement) in base.body.items():
            if parent == jid and link in links:
                total += placement.act(_link_inertia(links[link]))
        model.inertias[jid] = total

    joint_specs = {j.name: j for j in desc.joints}
    origins = {name: list(j.xyz) for name, j in joint_specs.items()}
    moved = set()
    for (fld, target), x in values.items():
        if fld in ("x", "z"):
            origins[target][0 if fld == "x" else 2] = float(x)
            moved.add(target)
    for target in moved:
        spec = joint_specs[target]
        parent_placement = base.body[spec.parent][1]
        model.jointPlacements[model.getJointId(target)] = parent_placement * pin.SE3(
            files.rotation(spec.rpy), np.array(origins[target])
        )

    gravity = float(values.get(("gravity", ""), DEFAULT_GRAVITY))
    model.gravity.linear = np.array([0.0, 0.0, -gravity])

    radius = float(values.get(("radius", ""), desc.foot.radius))
    fid, placement = base.body[desc.foot.link]
    if ("radius", "") in values:
        frame = model.frames[base.contact_frame]
        frame.placement = _contact_placement(placement, desc.foot, radius)
        model.frames[base.contact_frame] = frame

    names = tuple(model.names[1:])
    spring_list = []
    for s in desc.springs:
        jid = model.getJointId(s.joint)
        law = values.get(("law", s.joint), s.law)
        stiffness = float(values.get(("stiffness", s.joint), s.stiffness))
        rest = float(values.get(("rest", s.joint), s.rest))
        spring_list.append(Spring(s.joint, springs.law(str(law)), stiffness, rest, jid - 1))
    spring_list.sort(key=lambda s: s.index)
    q_names = BASE_NAMES + tuple(desc.symbols.get(n, n) for n in names[3:])
    _check_names(q_names, names, source)

    rest_q = np.zeros(model.nq)
    for s in spring_list:
        rest_q[s.index] = s.rest
    data = model.createData()
    held = _held_joints(model, data, rest_q)
    sprung = {s.index: s for s in spring_list}
    for i in held:
        if i not in sprung:
            raise HopperModelError(
                f"{source}: joint {names[i]!r} moves no mass or inertia and has no spring; give it a "
                "<hopper:spring> (it is then held at the spring's rest in flight) or mass below it"
            )
    layout = StateLayout(q_names, tuple(held), tuple(sprung[i].rest for i in held))
    _check_masses(model, names, desc, source)
    _check_flight_and_stance(model, data, layout, base.contact_frame, rest_q, names, source)

    rest_leg = check_rest_leg(model, data, base.centre_frame, radius, rest_q, source)

    all_values = _values(base, links, origins, spring_list, radius, gravity)
    return Hopper(
        name=desc.name,
        source=source,
        model=model,
        data=data,
        layout=layout,
        springs=tuple(spring_list),
        foot=Foot(desc.foot.link, base.centre_frame, base.contact_frame, radius, fid),
        joint_names=names,
        trunk_link=_child(desc, names[2]),
        values=MappingProxyType(all_values),
        overrides=tuple(overrides.items()),
        guess=_guess(desc, layout, all_values),
        rest_configuration=rest_q,
        rest_leg_length=rest_leg,
        standing_height=float(radius - data.oMf[base.centre_frame].translation[2]),
        q_units=tuple(
            "m" if model.joints[j].shortname() in PRISMATIC else "rad" for j in range(1, model.njoints)
        ),
        _base=base,
    )


def _child(desc: Description, joint: str) -> str:
    return next(j.child for j in desc.joints if j.name == joint)


def _check_names(q_names: tuple[str, ...], joints: tuple[str, ...], source: str) -> None:
    for i, n in enumerate(q_names[3:], 3):
        if n in q_names[:i] or n.endswith("dot") or not n.isidentifier():
            raise HopperModelError(
                f"{source}: joint {joints[i]!r} gives the coordinate name {n!r}, which is taken or not an identifier "
                "without a 'dot' ending; rename the joint or give it a <hopper:coordinate symbol=...>"
            )


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """``M(q)`` as a full symmetric copy (older Pinocchio fills the upper triangle only)."""
    M = pin.crba(model, data, q).copy()
    return np.triu(M) + np.triu(M, 1).T


def check_rest_leg(model: pin.Model, data: pin.Data, centre_frame: int, radius: float, rest_q: np.ndarray,
                   source: str) -> float:  # fmt: skip
    """The hip to foot-centre distance at the rest configuration ``rest_q`` (m); HopperModelError
    if the foot centre is not below the hip or the foot sphere does not fit in the leg."""
    pin.framesForwardKinematics(model, data, rest_q)
    leg = data.oMf[centre_frame].translation - data.oMi[4].translation
    rest_leg = float(math.hypot(leg[0], leg[2]))
    if leg[2] >= 0:
        raise HopperModelError(
            f"{source}: at rest (every spring at its rest, theta = 0) the foot centre is not below the hip "
            f"(it is {leg[2]:+.4g} m above it); check the leg's rest length and joint origins"
        )
    if radius >= rest_leg:
        raise HopperModelError(
            f"{source}: foot radius {radius:g} m is not smaller than the leg ({rest_leg:.4g} m from hip to foot centre at rest)"
        )
    return rest_leg


def _held_joints(model: pin.Model, data: pin.Data, rest_q: np.ndarray) -> list[int]:
    cols = np.zeros(model.nv)
    for q in _sample_configurations(model):
        M = mass_matrix(model, data, rest_q + q)
        cols = np.maximum(cols, np.abs(M).max(axis=0))
    scale = cols.max()
    return [i for i in range(3, model.nv) if cols[i] <= 1e-12 * scale]


def _check_masses(model: pin.Model, names: tuple[str, ...], desc: Description, source: str) -> None:
    trunk = model.inertias[3]
    if trunk.mass <= 0:
        raise HopperModelError(
            f"{source}: trunk link {_child(desc, names[2])!r} (child of {names[2]!r}) has mass {trunk.mass}; "
            "expected a positive mass"
        )


def _check_flight_and_stance(
    model: pin.Model,
    data: pin.Data,
    layout: StateLayout,
    contact: int,
    rest_q: np.ndarray,
    names: tuple[str, ...],
    source: str,
) -> None:
    free = list(layout.free)
    for dq in _sample_configurations(model):
        q = rest_q + dq
        M = mass_matrix(model, data, q)
        Mf = M[np.ix_(free, free)]
        w, V = np.linalg.eigh(Mf)
        if w[0] <= 1e-10 * w[-1]:
            joint = names[free[int(np.argmax(np.abs(V[:, 0])))]]
            raise HopperModelError(
                f"{source}: flight dynamics are singular along joint {joint!r} (no mass or inertia moves with it "
                "while other joints are free); add inertia or a spring so that it is held"
            )
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, contact, _LWA)[0:3:2]
        n = model.nv
        K = np.zeros((n + 2, n + 2))
        K[:n, :n], K[:n, n:], K[n:, :n] = M, J.T, J
        s, V = np.linalg.svd(K)[1:]
        if s[-1] <= 1e-12 * s[0]:
            joint = names[int(np.argmax(np.abs(V[-1, :n])))]
            raise HopperModelError(
                f"{source}: stance dynamics (foot pinned) are singular along joint {joint!r}; "
                "the massless joints cannot be determined by the contact"
            )


def _values(base, links, origins, spring_list, radius, gravity) -> dict[str, float | str]:
    """Every registry value (SI units) under its name and aliases."""
    out: dict[str, float | str] = {}
    for name, p in base.registry.items():
        if p.field in ("mass", "inertia"):
            inertial = links.get(p.target)
            v = 0.0 if inertial is None else (inertial.mass if p.field == "mass" else inertial.inertia[1][1])
        elif p.field in ("x", "z"):
            v = origins[p.target][0 if p.field == "x" else 2]
        elif p.field in ("stiffness", "rest", "law"):
            s = next(s for s in spring_list if s.joint == p.target)
            v = s.law.name if p.field == "law" else getattr(s, p.field)
        elif p.field == "radius":
            v = radius
        elif p.field == "gravity":
            v = gravity
        else:
            continue
        out[name] = v if isinstance(v, str) else float(v) * p.scale + 0.0
    return out


def _guess(desc: Description, layout: StateLayout, values: Mapping[str, float | str]) -> np.ndarray | None:
    """The first stored guess whose conditions hold (``foot.radius="0.05"`` ...) and whose length
    fits the section (a parameter change can change the section), else None."""
    for g in desc.guesses:
        ok = True
        for key, want in g.when:
            if key not in values:
                raise HopperModelError(
                    f"{desc.source}: <hopper:guess {key}=...>: {_unknown(key, {k: 0 for k in values})}"
                )
            have = values[key]
            try:
                ok = ok and abs(float(have) - float(want)) <= 1e-12 * max(1.0, abs(float(want)))
            except ValueError:
                ok = ok and str(have) == want
        if ok and len([p for p in g.text.split(",") if p.strip()]) == layout.section_size:
            try:
                return layout.parse(g.text, f"{desc.source}: <hopper:guess reduced_state")
            except ValueError as exc:
                raise HopperModelError(str(exc)) from None
    return None

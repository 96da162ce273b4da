"""Robot files -> a checked hopper model: URDF (or xacro) + hopper:* extension elements.

URDF has no springs, so a hopper file carries namespaced extension elements (namespace
``urn:hopper-pin:1``) that Pinocchio ignores and this module parses::

    <hopper:spring joint="hip" law="cubic" stiffness="10" rest="0"/>
    <hopper:spring joint="leg" law="linear" stiffness="3000" rest="0.5"/>
    <hopper:foot link="foot" radius="0.05"/>
    <hopper:guess reduced_state="z,theta,phi,xdot,thetadot,phidot"/>   (optional)

Physical parameters can be overridden by name (:data:`PARAMETER_NAMES`); an override edits the
robot file's XML before Pinocchio reads it, so the model is always built from one file.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import springs
from .springs import Spring
from .state import parse_apex

NS = "urn:hopper-pin:1"
MODEL_NAMES = ("chls", "chcs", "utls", "utcs", "utes")
JOINT_ROLES = ("base_x", "base_z", "pitch", "hip", "leg")
JOINT_TYPES = ("JointModelPX", "JointModelPZ", "JointModelRY", "JointModelRY", "JointModelPZ")
DEFAULT_GRAVITY = 9.81

PARAMETER_NAMES = {
    "trunk.mass": "trunk mass M (kg)",
    "trunk.inertia": "trunk inertia J_b about the CoM (kg m^2)",
    "leg.inertia": "equivalent leg inertia J_l (kg m^2)",
    "d": "hip offset below the CoM along the trunk axis (m)",
    "hip.law": "hip spring law (" + ", ".join(springs.LAWS) + ")",
    "hip.stiffness": "hip spring stiffness K_h (Nm/rad, Nm/rad^3 or Nm by law)",
    "hip.rest": "hip spring rest angle phi0 (rad)",
    "leg.stiffness": "leg spring stiffness K_l (N/m)",
    "leg.rest": "leg rest length l0 (m)",
    "foot.radius": "foot sphere radius r (m), 0 for a point foot",
    "gravity": "gravitational acceleration g (m/s^2)",
}


class HopperModelError(ValueError):
    """A robot file or parameter that cannot make a valid hopper; the message is one line."""


@dataclass(frozen=True)
class HopperParameters:
    """Physical parameters read back from the loaded model (SI units)."""

    trunk_mass: float
    trunk_inertia: float
    leg_inertia: float
    d: float
    leg_rest: float
    leg_stiffness: float
    hip_law: str
    hip_stiffness: float
    hip_rest: float
    foot_radius: float
    gravity: float

    def as_dict(self) -> dict[str, float | str]:
        """The parameters under their override names (:data:`PARAMETER_NAMES`)."""
        return {
            "trunk.mass": self.trunk_mass,
            "trunk.inertia": self.trunk_inertia,
            "leg.inertia": self.leg_inertia,
            "d": self.d,
            "hip.law": self.hip_law,
            "hip.stiffness": self.hip_stiffness,
            "hip.rest": self.hip_rest,
            "leg.stiffness": self.leg_stiffness,
            "leg.rest": self.leg_rest,
            "foot.radius": self.foot_radius,
            "gravity": self.gravity,
        }


@dataclass(frozen=True)
class Hopper:
    """A loaded hopper: Pinocchio model and data, springs, frames and parameters.

    ``model`` and the frame ids are fixed; ``data`` is this object's own buffer (Pinocchio style),
    so one ``Hopper`` must not be shared between threads.
    """

    name: str
    source: str
    urdf: str
    model: pin.Model
    data: pin.Data
    joint_names: tuple[str, ...]
    hip: Spring
    leg: Spring
    foot_frame: int
    contact_frame: int
    params: HopperParameters
    guess: np.ndarray | None
    overrides: tuple[tuple[str, str], ...] = ()

    def with_parameters(self, overrides: Mapping[str, object]) -> Hopper:
        """A new hopper from the same robot file with further parameter overrides."""
        merged = dict(self.overrides)
        merged.update({k: str(v) for k, v in overrides.items()})
        return _build(self.urdf, self.source, self.name, merged)


def robots_dir() -> Path:
    """Where the bundled robot files are: inside the installed package, else the source tree."""
    packaged = Path(__file__).resolve().parent / "robots"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "robots"


def load(
    name_or_path: str | os.PathLike,
    overrides: Mapping[str, object] | None = None,
    xacro_args: Mapping[str, str] | Sequence[str] | None = None,
) -> Hopper:
    """Load a hopper by model name (``"utcs"``), ``.urdf`` path or ``.urdf.xacro`` path.

    ``overrides`` maps parameter names (:data:`PARAMETER_NAMES`, e.g. ``"hip.stiffness"``) to
    values; ``xacro_args`` are xacro arguments, as a mapping or as ``"key:=value"`` strings.
    Raises :class:`HopperModelError` with a one-line message naming the file and element.
    """
    text, source, name = _read_source(name_or_path, _xacro_mappings(xacro_args))
    return _build(text, source, name, {k: str(v) for k, v in (overrides or {}).items()})


def _xacro_mappings(args: Mapping[str, str] | Sequence[str] | None) -> dict[str, str]:
    if args is None:
        return {}
    if isinstance(args, Mapping):
        return {str(k): str(v) for k, v in args.items()}
    out = {}
    for arg in args:
        key, sep, value = str(arg).partition(":=")
        if not sep or not key:
            raise HopperModelError(f"xacro argument {arg!r}: expected key:=value")
        out[key] = value
    return out


def _read_source(name_or_path: str | os.PathLike, mappings: dict[str, str]) -> tuple[str, str, str]:
    text_name = str(name_or_path)
    if text_name in MODEL_NAMES and not Path(text_name).exists():
        path = robots_dir() / f"{text_name}.urdf"
    else:
        path = Path(text_name)
    if not path.is_file():
        known = ", ".join(MODEL_NAMES)
        raise HopperModelError(
            f"{text_name}: no such robot file or model name; expected one of {known} or a .urdf/.urdf.xacro path"
        )
    name = path.name.removesuffix(".xacro").removesuffix(".urdf")
    if path.name.endswith(".xacro"):
        import xacro

        declared = _xacro_arguments(path)
        unknown = sorted(set(mappings) - declared)
        if unknown:
            raise HopperModelError(
                f"{path}: unknown xacro argument(s) {', '.join(unknown)}; declared: {', '.join(sorted(declared))}"
            )
        try:
            doc = xacro.process_file(str(path), mappings=mappings)
        except Exception as exc:  # xacro raises many kinds; all mean a bad file or argument
            msg = " ".join(str(exc).split())
            raise HopperModelError(f"{path}: xacro failed: {msg}") from None
        return doc.toprettyxml(indent="  "), str(path), name
    if mappings:
        raise HopperModelError(f"{path}: xacro arguments given for a file that is not .xacro")
    try:
        return path.read_text(), str(path), name
    except (OSError, UnicodeDecodeError) as exc:
        raise HopperModelError(f"{path}: cannot read: {exc}") from None


def _xacro_arguments(path: Path) -> set[str]:
    """Names of the ``<xacro:arg>`` elements a xacro file declares."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise HopperModelError(f"{path}: not valid XML: {exc}") from None
    return {el.get("name", "") for el in root.iter("{http://www.ros.org/wiki/xacro}arg")}


def _number(value: str | None, where: str, positive: bool = False, nonneg: bool = False) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not math.isfinite(x):
        raise HopperModelError(f"{where}={value!r}: expected a finite number")
    if positive and x <= 0:
        raise HopperModelError(f"{where}={value!r}: expected a positive number")
    if nonneg and x < 0:
        raise HopperModelError(f"{where}={value!r}: expected a number >= 0")
    return x


def _find(root: ET.Element, tag: str, attr: str, value: str) -> ET.Element | None:
    for el in root.iter(tag):
        if el.get(attr) == value:
            return el
    return None


def _check_inertials(root: ET.Element, source: str) -> None:
    """Pinocchio reads a non-numeric mass as 0: every inertial must be numeric, and >= 0."""
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{source}: link {link.get('name')!r}"
        mass = inertial.find("mass")
        if mass is None:
            raise HopperModelError(f"{where}: <inertial> without <mass>; expected <mass value=...>")
        _number(mass.get("value"), f"{where}: <mass value", nonneg=True)
        inertia = inertial.find("inertia")
        if inertia is None:
            raise HopperModelError(f"{where}: <inertial> without <inertia>; expected ixx..izz")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            _number(inertia.get(key), f"{where}: <inertia {key}")
        for key in ("ixx", "iyy", "izz"):
            _number(inertia.get(key), f"{where}: <inertia {key}", nonneg=True)


def _spring_element(root: ET.Element, joint: str, source: str) -> ET.Element:
    el = _find(root, f"{{{NS}}}spring", "joint", joint)
    if el is None:
        raise HopperModelError(
            f'{source}: no <hopper:spring joint="{joint}" .../> element; every sprung joint '
            f"(hip, leg) needs one (namespace {NS})"
        )
    return el


def _parse_spring(el: ET.Element, source: str) -> Spring:
    joint = el.get("joint", "")
    where = f'{source}: <hopper:spring joint="{joint}"'
    try:
        law = springs.law(el.get("law", ""))
    except ValueError as exc:
        raise HopperModelError(f"{where}>: {exc}") from None
    return Spring(
        joint,
        law,
        _number(el.get("stiffness"), f"{where} stiffness", nonneg=True),
        _number(el.get("rest"), f"{where} rest"),
    )


def _pinocchio_model(text: str, source: str) -> pin.Model:
    try:
        model = pin.buildModelFromXML(text)
    except Exception as exc:
        msg = " ".join(str(exc).split())
        raise HopperModelError(f"{source}: Pinocchio cannot build a model: {msg}") from None
    names = tuple(model.names[1:])
    types = tuple(j.shortname() for j in model.joints[1:])
    if types != JOINT_TYPES:
        chain = ", ".join(f"{n} ({t.removeprefix('JointModel')})" for n, t in zip(names, types))
        raise HopperModelError(
            f"{source}: joint chain is [{chain}]; expected five joints prismatic x, prismatic z, "
            "revolute pitch, revolute hip, prismatic leg (Pinocchio types PX, PZ, RY, RY, PZ; "
            "flip frames with <origin rpy>, not axes; see README)"
        )
    return model


def _apply_overrides(
    root: ET.Element, names: tuple[str, ...], overrides: Mapping[str, str], source: str
) -> float:
    """Edit the XML tree in place; returns gravity (not part of URDF)."""
    gravity = DEFAULT_GRAVITY
    joints = dict(zip(JOINT_ROLES, names))
    links = {
        j.get("name"): j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None
    }

    def inertial(role: str) -> ET.Element:
        link = _find(root, "link", "name", links[joints[role]])
        el = link.find("inertial") if link is not None else None
        if el is None:
            raise HopperModelError(f"{source}: link of joint {joints[role]!r} has no <inertial> to override")
        return el

    for key, value in overrides.items():
        where = f"parameter {key}"
        if key not in PARAMETER_NAMES:
            raise HopperModelError(f"unknown parameter {key!r}; expected one of {', '.join(PARAMETER_NAMES)}")
        if key == "hip.law":
            try:
                springs.law(value)
            except ValueError as exc:
                raise HopperModelError(f"{where}: {exc}") from None
            _spring_element(root, joints["hip"], source).set("law", value)
            continue
        x = _number(
            value,
            where,
            nonneg=key not in ("d", "hip.rest"),
            positive=key in ("trunk.mass", "trunk.inertia", "leg.inertia", "leg.rest", "gravity"),
        )
        text = repr(x)
        if key == "trunk.mass":
            inertial("pitch").find("mass").set("value", text)
        elif key in ("trunk.inertia", "leg.inertia"):
            inertial("pitch" if key == "trunk.inertia" else "hip").find("inertia").set("iyy", text)
        elif key == "d":
            hip = _find(root, "joint", "name", joints["hip"])
            origin = hip.find("origin")
            if origin is None:
                origin = ET.SubElement(hip, "origin")
            origin.set("xyz", f"0 0 {-x!r}")
        elif key.startswith("hip.") or key.startswith("leg."):
            role, attr = key.split(".")
            _spring_element(root, joints[role], source).set(attr, text)
        elif key == "foot.radius":
            foot = root.find(f"{{{NS}}}foot")
            if foot is None:
                raise HopperModelError(f'{source}: no <hopper:foot link="..." radius="..."/> to override')
            foot.set("radius", text)
            link = _find(root, "link", "name", foot.get("link", ""))
            for sphere in link.iter("sphere") if link is not None else ():
                sphere.set("radius", repr(x if x > 0 else 0.025))
        elif key == "gravity":
            gravity = x
    return gravity


def _build(text: str, source: str, name: str, overrides: Mapping[str, str]) -> Hopper:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise HopperModelError(f"{source}: not valid XML: {exc}") from None
    if root.tag != "robot":
        raise HopperModelError(f"{source}: root element is <{root.tag}>; expected <robot>")
    _check_inertials(root, source)
    names = tuple(_pinocchio_model(text, source).names[1:])
    gravity = DEFAULT_GRAVITY
    if overrides:
        gravity = _apply_overrides(root, names, overrides, source)
        _check_inertials(root, source)
        text = ET.tostring(root, encoding="unicode")
    model = _pinocchio_model(text, source)
    model.gravity.linear = np.array([0.0, 0.0, -gravity])

    hip = _parse_spring(_spring_element(root, names[3], source), source)
    leg = _parse_spring(_spring_element(root, names[4], source), source)
    if leg.law.name != "linear":
        raise HopperModelError(
            f'{source}: <hopper:spring joint="{leg.joint}" law="{leg.law.name}">: expected law="linear" for the leg'
        )
    if leg.rest <= 0:
        raise HopperModelError(
            f'{source}: <hopper:spring joint="{leg.joint}" rest="{leg.rest}">: expected a positive rest length l0'
        )

    foot_el = root.find(f"{{{NS}}}foot")
    if foot_el is None:
        raise HopperModelError(
            f'{source}: no <hopper:foot link="..." radius="..."/> element (namespace {NS})'
        )
    foot_link = foot_el.get("link", "")
    radius = _number(foot_el.get("radius"), f'{source}: <hopper:foot link="{foot_link}" radius', nonneg=True)
    if not model.existFrame(foot_link):
        raise HopperModelError(f'{source}: <hopper:foot link="{foot_link}">: no such link')
    foot_frame = model.getFrameId(foot_link)
    if model.frames[foot_frame].parentJoint != 5:
        raise HopperModelError(
            f'{source}: <hopper:foot link="{foot_link}">: expected the link moved by the leg joint {names[4]!r}'
        )
    foot = model.frames[foot_frame]
    contact = pin.Frame(
        "contact",
        foot.parentJoint,
        foot_frame,
        foot.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, radius])),
        pin.FrameType.OP_FRAME,
    )
    contact_frame = model.addFrame(contact)

    guess = None
    guess_el = root.find(f"{{{NS}}}guess")
    if guess_el is not None:
        try:
            guess = parse_apex(guess_el.get("reduced_state", ""), f"{source}: <hopper:guess reduced_state")
        except ValueError as exc:
            raise HopperModelError(str(exc)) from None

    params = _check_masses_and_kinematics(model, source, names, hip, leg, radius, gravity)
    return Hopper(
        name=name,
        source=source,
        urdf=text,
        model=model,
        data=model.createData(),
        joint_names=names,
        hip=hip,
        leg=leg,
        foot_frame=foot_frame,
        contact_frame=contact_frame,
        params=params,
        guess=guess,
        overrides=tuple(overrides.items()),
    )


def _check_masses_and_kinematics(
    model: pin.Model,
    source: str,
    names: tuple[str, ...],
    hip: Spring,
    leg: Spring,
    radius: float,
    gravity: float,
) -> HopperParameters:
    inertias = model.inertias
    for j in (1, 2):
        if inertias[j].mass != 0.0:
            raise HopperModelError(
                f"{source}: link after joint {names[j - 1]!r} has mass {inertias[j].mass}; expected 0 (massless base links)"
            )
    trunk = inertias[3]
    if trunk.mass <= 0:
        raise HopperModelError(
            f"{source}: trunk link (child of {names[2]!r}) has mass {trunk.mass}; expected a positive mass"
        )
    if np.linalg.norm(trunk.lever) > 1e-12:
        raise HopperModelError(
            f"{source}: trunk CoM is at {trunk.lever.tolist()}; expected it at the {names[2]!r} joint origin"
        )
    if trunk.inertia[1, 1] <= 0:
        raise HopperModelError(
            f"{source}: trunk link has iyy = {trunk.inertia[1, 1]}; expected a positive inertia J_b"
        )
    if inertias[4].mass != 0.0 or inertias[5].mass != 0.0:
        raise HopperModelError(
            f"{source}: leg and foot links must have mass 0 (the leg's mass is lumped into the trunk; the foot is massless)"
        )
    if inertias[4].inertia[1, 1] <= 0:
        raise HopperModelError(
            f"{source}: leg link has iyy = {inertias[4].inertia[1, 1]}; expected a positive inertia J_l"
        )
    data = model.createData()
    q0 = np.zeros(model.nq)
    pin.forwardKinematics(model, data, q0)
    hip_pos = data.oMi[4].translation
    d = 0.0 - float(hip_pos[2])
    if abs(hip_pos[0]) > 1e-12 or abs(hip_pos[1]) > 1e-12:
        raise HopperModelError(
            f"{source}: hip joint {names[3]!r} at {hip_pos.tolist()} for q = 0; expected it on the trunk axis below the CoM"
        )
    for q in (np.array([0.1, 0.7, 0.3, -0.4, 0.45]), np.array([-0.2, 1.1, -0.5, 0.9, 0.6])):
        pin.framesForwardKinematics(model, data, q)
        x, z, th, ph, ln = q
        expected = np.array(
            [x + d * math.sin(th) + ln * math.sin(th + ph), z - d * math.cos(th) - ln * math.cos(th + ph)]
        )
        got = data.oMi[5].translation[[0, 2]]
        com = pin.centerOfMass(model, data, q)[[0, 2]]
        if np.abs(got - expected).max() > 1e-9 or np.abs(com - q[:2]).max() > 1e-9:
            raise HopperModelError(
                f"{source}: kinematics do not follow DESIGN.md (foot = hip + l (sin(theta+phi), -cos(theta+phi)), "
                f"CoM = (x, z)); check joint axes and <origin rpy> (see README, 'Robot files')"
            )
    return HopperParameters(
        trunk_mass=float(trunk.mass),
        trunk_inertia=float(trunk.inertia[1, 1]),
        leg_inertia=float(inertias[4].inertia[1, 1]),
        d=d,
        leg_rest=leg.rest,
        leg_stiffness=leg.stiffness,
        hip_law=hip.law.name,
        hip_stiffness=hip.stiffness,
        hip_rest=hip.rest,
        foot_radius=radius,
        gravity=gravity,
    )

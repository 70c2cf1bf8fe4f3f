"""URDF validation and canonicalisation: one sane model text for every parser.

Both the Pinocchio path and the native reimplementation read the *canonical* URDF this module
writes, never the user's file. Parsing the user's text here, once, is what makes the two
paths see the same model, and it is where untrusted XML is defused:

* the XML is parsed with ``defusedxml`` (no DOCTYPE, no entities, no external references) under
  a size cap; a link cap and a chain-depth cap bound what the parsers downstream will build;
* structure is checked: one named ``<robot>`` (urdfdom refuses a nameless one too), unique link
  and joint names of at most :data:`MAX_NAME_CHARS` characters, existing parents and children,
  names without invisible characters (:func:`name_problem`: control, format — bidi overrides,
  zero-width — line and paragraph separators, and spaces other than U+0020; names are echoed
  in answers, terminals and HTTP headers),
  one parent per link, one root, no loops, known joint types, finite numbers, non-zero axes,
  ``lower <= upper``, mimic references that exist;
* magnitudes are bounded (:data:`MAX_LENGTH` for positions, :data:`MAX_ANGLE` for angles,
  :data:`MAX_FACTOR` for mimic multipliers and offsets, :data:`MAX_PHYSICAL` for masses,
  inertias, efforts and velocities), so that no product the analyses form overflows to
  ``inf`` or ``nan`` (a 1e300 origin times a 1e308 mimic multiplier would);
* joint axes are normalised (Pinocchio normalises, yourdfpy does not: a ``0 0 5`` prismatic axis
  would otherwise move 5× further on one path), and the change is noted; the norm is taken of the
  axis scaled by its largest entry, so ``1e308 1e308 0`` is the unit axis it means, not an
  overflow to a zero axis;
* a link and a joint may share a name (urdfdom allows it; z1 and so100 do it): the frame of that
  name is the link's, and a note says so — the joint's own frame is its child link's frame, which
  is listed under the child's name, so no frame is lost;
* geometry (visual, collision, meshes), transmissions, Gazebo and sensor elements are dropped,
  so loading never opens a mesh file or resolves a ``package://`` URI;
* joints may be *locked* at a value: the joint becomes ``fixed`` with its motion folded into
  its origin (how the Panda's fingers are kept out of its 7-joint arm);
* links and joints are written in depth-first order from the root, siblings by joint name,
  the order in which Pinocchio numbers joints, so "the model's joint order" is the same on every path.
"""

from __future__ import annotations

import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field
from xml.etree.ElementTree import Element

import numpy as np

from ..core import numerics
from ..core.errors import UnsupportedModelError, URDFError
from ..core.spatial import Pose, matrix_to_rpy, rpy_to_matrix
from .safe_xml import parse_untrusted

__all__ = [
    "MAX_ANGLE",
    "MAX_FACTOR",
    "MAX_LENGTH",
    "MAX_NAME_CHARS",
    "MAX_PHYSICAL",
    "MOVING_TYPES",
    "CanonicalURDF",
    "InertialSpec",
    "JointSpec",
    "LinkSpec",
    "Mimic",
    "ParseLimits",
    "canonicalize",
    "check_name",
    "name_problem",
]

#: Joint types that carry a joint velocity variable.
MOVING_TYPES = ("revolute", "continuous", "prismatic")
_KNOWN_TYPES = (*MOVING_TYPES, "fixed")
_UNSUPPORTED_TYPES = ("floating", "planar")
#: A revolute or prismatic ``<limit>`` bound of this magnitude or more [rad or m] is a placeholder
#: for "no limit" (iris's rotors write ±1e16, rtb-data's mobile bases ±999999) and the joint is read
#: as unlimited: the numerical policy's threshold (:data:`jacserve.core.numerics.PLACEHOLDER_LIMIT`).
#: Anything smaller is a real limit and is kept, multi-turn revolute ranges (±200 rad, 31.8 turns)
#: included.
_PLACEHOLDER_LIMIT = numerics.PLACEHOLDER_LIMIT
#: One turn [rad]; revolute limits beyond it (by more than the slack [rad], so that a rounded
#: ±6.28319 is not flagged) are kept and noted as multi-turn.
_TURN = 2.0 * np.pi
_TURN_SLACK = 1e-3
#: Largest entry of ``|rpy_to_matrix(rpy) - R|`` [-] accepted when a locked joint's new origin
#: rotation ``R`` is written as URDF ``rpy``: absolute, no relative part (the stable
#: ``matrix_to_rpy`` reproduces ``R`` to ~1e-15).
_LOCK_ROTATION_TOL = 1e-12
#: Longest robot, link or joint name [characters]: names are copied into every answer.
MAX_NAME_CHARS = 256
#: Largest position magnitude accepted: origins, centres of mass, lock values of prismatic joints [m].
MAX_LENGTH = 1e6
#: Largest angle magnitude accepted: origin rpy, lock values of revolute joints [rad].
MAX_ANGLE = 1e6
#: Largest mimic multiplier and offset magnitude accepted [-, rad or m].
MAX_FACTOR = 1e6
#: Largest mass [kg], inertia [kg·m²], effort [N·m or N] and velocity limit [rad/s or m/s] accepted.
MAX_PHYSICAL = 1e15


@dataclass(frozen=True)
class ParseLimits:
    """Caps applied before any parser sees a URDF: bytes, links and kinematic-chain depth."""

    max_bytes: int = 8_000_000
    max_links: int = 2_000
    max_depth: int = 500


@dataclass(frozen=True)
class Mimic:
    """``q_joint = multiplier * q_primary + offset`` [rad or m]."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class JointSpec:
    """One validated URDF joint; ``xyz`` [m], ``rpy`` [rad], ``axis`` a unit vector in the joint frame."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float | None = None
    upper: float | None = None
    effort: float | None = None
    velocity: float | None = None
    mimic: Mimic | None = None

    @property
    def moving(self) -> bool:
        """Whether the joint carries a joint variable (its own or, for a mimic, its primary's)."""
        return self.type in MOVING_TYPES


@dataclass(frozen=True)
class InertialSpec:
    """A link's mass [kg], centre of mass pose and inertia (ixx ixy ixz iyy iyz izz) [kg·m²]."""

    mass: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class LinkSpec:
    """One validated URDF link (geometry dropped)."""

    name: str
    inertial: InertialSpec | None = None


@dataclass(frozen=True)
class CanonicalURDF:
    """The validated model: specs in depth-first order, notes on what was changed, and its text."""

    name: str
    root: str
    links: tuple[LinkSpec, ...]
    joints: tuple[JointSpec, ...]
    xml: str
    notes: tuple[str, ...] = field(default=())

    @property
    def sha256(self) -> str:
        """Content hash of the canonical text (the service's model id)."""
        import hashlib  # on use: loading a model needs no hash

        return hashlib.sha256(self.xml.encode()).hexdigest()

    def joint(self, name: str) -> JointSpec:
        """The joint spec named ``name``."""
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)


def _tag(el: Element) -> str:
    return el.tag.split("}")[-1] if isinstance(el.tag, str) else ""


def _bounded(values: tuple[float, ...], bound: float | None, where: str, text: str) -> None:
    if bound is not None and any(abs(v) > bound for v in values):
        raise URDFError(f"{where} must be within ±{bound:g}, got {text.strip()[:60]!r}")


def _floats(
    text: str | None, n: int, where: str, default: tuple[float, ...], bound: float | None = None
) -> tuple[float, ...]:
    if text is None:
        return default
    tokens = text.split()
    try:
        values = tuple(float(t) for t in tokens)
    except ValueError:
        values = ()
    if len(values) != n or not all(np.isfinite(values)):
        raise URDFError(f"{where} must be {n} finite numbers, got {text.strip()[:60]!r}")
    _bounded(values, bound, where, text)
    return values


def _float(
    text: str | None, where: str, default: float | None, bound: float | None = MAX_PHYSICAL
) -> float | None:
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        raise URDFError(f"{where} must be a number, got {text.strip()[:60]!r}") from None
    if not np.isfinite(value):
        raise URDFError(f"{where} must be finite, got {text.strip()[:60]!r}")
    _bounded((value,), bound, where, text)
    return value


#: Unicode general categories a name may not hold: controls (CR, LF, tab, …), format characters
#: (bidi overrides such as U+202E, zero-width U+200B), surrogates, line and paragraph separators.
#: Space separators (``Zs``) are refused too, except the plain space U+0020.
_INVISIBLE_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})
_UNNAMED = {"Cc": "a control character", "Cs": "a surrogate", "Cf": "a format character"}


def name_problem(value: str) -> str | None:
    """What makes ``value`` unusable as a name, or ``None``: the first invisible character, described.

    A name (robot, link, joint, frame) may hold any visible character and the space U+0020, but
    no character of the categories Cc, Cf, Cs, Zl or Zp and no space separator (Zs) other than
    U+0020: such names would look like another name on a terminal, or break a header line.

    Returns:
        e.g. ``"U+202E (RIGHT-TO-LEFT OVERRIDE) at position 3"``, or ``None`` if the name is fine.
    """
    for k, char in enumerate(value):
        category = unicodedata.category(char)
        if category in _INVISIBLE_CATEGORIES or (category == "Zs" and char != " "):
            label = unicodedata.name(char, "") or _UNNAMED.get(category, category)
            return f"U+{ord(char):04X} ({label}) at position {k}"
    return None


def check_name(value: str, what: str, *, field: str | None = None) -> str:
    """``value`` if it is a usable name (:func:`name_problem`), else a one-line :class:`URDFError`.

    Args:
        value: the name.
        what: how to call it in the message (``"a link"``, ``"the frame"``).
        field: the argument the error is about, when there is one.

    Raises:
        URDFError: the name holds a control, format or separator character; the message names
            the name and the character.
    """
    problem = name_problem(value)
    if problem is not None:
        raise URDFError(
            f"{what} name {value[:40]!r} holds {problem}; names may not hold control, format (bidi, "
            "zero-width) or separator characters other than the space U+0020",
            field=field,
        )
    return value


def _name(value: str | None, what: str) -> str | None:
    """``value`` if it is a usable name of at most :data:`MAX_NAME_CHARS` characters (``None`` passes)."""
    if value is not None and len(value) > MAX_NAME_CHARS:
        raise URDFError(f"{what} name {value[:40]!r}… is {len(value)} characters; at most {MAX_NAME_CHARS}")
    return value if value is None else check_name(value, what)


def _parse_xml(text: str | bytes, limits: ParseLimits, source: str) -> Element:
    data = text.encode() if isinstance(text, str) else bytes(text)
    if len(data) > limits.max_bytes:
        raise URDFError(f"{source}: URDF is {len(data)} bytes, over the {limits.max_bytes}-byte limit")
    xacro = f"{source}: this is a xacro file; expand it first (xacro FILE > out.urdf)"
    root = parse_untrusted(
        data, source, "a URDF", URDFError, malformed=lambda exc: xacro if b"<xacro:" in data else None
    )
    if any(isinstance(el.tag, str) and "xacro" in el.tag.split("}")[0] for el in root.iter()):
        raise URDFError(xacro)
    if _tag(root) != "robot":
        raise URDFError(
            f"{source}: the root element is <{_tag(root)[:80]}>; a URDF needs <robot>, an MJCF model <mujoco>"
        )
    return root


def _parse_inertial(el: Element | None, where: str) -> InertialSpec | None:
    if el is None:
        return None
    origin = el.find("origin")
    mass_el = el.find("mass")
    inertia_el = el.find("inertia")
    mass = _float(mass_el.get("value") if mass_el is not None else None, f"{where} <mass>", 0.0)
    if mass < 0:
        raise URDFError(f"{where} <mass> must be non-negative, got {mass}")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    inertia = tuple(
        _float(inertia_el.get(k) if inertia_el is not None else None, f"{where} <inertia {k}>", 0.0)
        for k in keys
    )
    return InertialSpec(
        mass=mass,
        xyz=_floats(
            origin.get("xyz") if origin is not None else None,
            3,
            f"{where} <origin xyz>",
            (0.0,) * 3,
            MAX_LENGTH,
        ),
        rpy=_floats(
            origin.get("rpy") if origin is not None else None,
            3,
            f"{where} <origin rpy>",
            (0.0,) * 3,
            MAX_ANGLE,
        ),
        inertia=inertia,
    )


def _joint_type(el: Element, where: str) -> str:
    jtype = (el.get("type") or "").strip()
    if jtype in _UNSUPPORTED_TYPES:
        raise UnsupportedModelError(
            f"{where} is of type {jtype}; jacserve analyses fixed-base arms with revolute, "
            "continuous, prismatic and fixed joints"
        )
    if jtype not in _KNOWN_TYPES:
        raise URDFError(f"{where} has unknown type {jtype!r}; valid types: {', '.join(_KNOWN_TYPES)}")
    return jtype


def _parse_axis(el: Element, jtype: str, where: str, notes: list[str]) -> tuple[float, float, float]:
    axis_el = el.find("axis")
    axis = _floats(
        axis_el.get("xyz") if axis_el is not None else None, 3, f"{where} <axis xyz>", (1.0, 0.0, 0.0)
    )
    if jtype not in MOVING_TYPES:
        return axis
    largest = max(abs(a) for a in axis)
    if largest < 1e-12:
        raise URDFError(f"{where} has a zero <axis>; a {jtype} joint needs a direction")
    # Scaled by its largest entry first: the squares of 1e308 entries would overflow to inf
    # (and the axis to zero); the scaled norm is in [1, sqrt 3], then the true norm is exact.
    scaled = np.asarray(axis) / largest
    unit = scaled / float(np.linalg.norm(scaled))
    norm = largest * float(np.linalg.norm(scaled))
    if abs(norm - 1.0) > 1e-9:
        notes.append(f"{where}: axis {axis} normalised (norm {norm:.6g})")
    return tuple(float(a) for a in unit)


def _position_limits(
    jtype: str, lower: float, upper: float, where: str, notes: list[str]
) -> tuple[float | None, float | None]:
    """Read ``<limit lower upper>`` [rad or m]: ``(None, None)`` where they stand for no limit.

    ``lower = upper = 0`` and any bound of magnitude ``>=`` :data:`_PLACEHOLDER_LIMIT` are
    placeholders; real limits are kept, revolute ones beyond a turn with a multi-turn note.
    """
    if lower > upper:
        raise URDFError(f"{where} has <limit lower={lower}> above upper={upper}")
    if lower == upper == 0.0:
        notes.append(f"{where}: limits lower = upper = 0 read as no limits")
        return None, None
    largest = max(abs(lower), abs(upper))
    if largest >= _PLACEHOLDER_LIMIT:  # e.g. ±1e16 (iris rotors) or ±999999 as "unlimited"
        notes.append(
            f"{where}: limits [{lower:g}, {upper:g}] are placeholders for no limit "
            f"(|bound| >= {_PLACEHOLDER_LIMIT:g}), read as unlimited"
        )
        return None, None
    if jtype == "revolute" and largest > _TURN + _TURN_SLACK:
        notes.append(
            f"{where}: multi-turn limits [{lower:g}, {upper:g}] rad ({largest / _TURN:.1f} turns) kept"
        )
    return lower, upper


def _parse_limit(
    el: Element, jtype: str, where: str, notes: list[str]
) -> tuple[float | None, float | None, float | None, float | None]:
    """``(lower, upper, effort, velocity)`` of a joint's ``<limit>`` [rad or m, N·m or N, rad/s or m/s]."""
    limit = el.find("limit")
    if limit is None:
        if jtype in ("revolute", "prismatic"):
            notes.append(f"{where}: no <limit>, treated as unlimited")
        return None, None, None, None
    effort = _float(limit.get("effort"), f"{where} <limit effort>", None)
    velocity = _float(limit.get("velocity"), f"{where} <limit velocity>", None)
    lower = upper = None
    if jtype in ("revolute", "prismatic"):
        lower, upper = _position_limits(
            jtype,
            _float(limit.get("lower"), f"{where} <limit lower>", 0.0, None),  # ±1e16: "no limit"
            _float(limit.get("upper"), f"{where} <limit upper>", 0.0, None),
            where,
            notes,
        )
    return lower, upper, effort, velocity


def _parse_mimic(el: Element, jtype: str, where: str) -> Mimic | None:
    mimic_el = el.find("mimic")
    if mimic_el is None or jtype not in MOVING_TYPES:
        return None
    primary = mimic_el.get("joint")
    if not primary:
        raise URDFError(f"{where} <mimic> needs a joint attribute")
    return Mimic(
        joint=primary,
        multiplier=_float(mimic_el.get("multiplier"), f"{where} <mimic multiplier>", 1.0, MAX_FACTOR),
        offset=_float(mimic_el.get("offset"), f"{where} <mimic offset>", 0.0, MAX_FACTOR),
    )


def _parse_joint(el: Element, notes: list[str]) -> JointSpec:
    name = _name(el.get("name"), "a joint")
    if not name:
        raise URDFError("a <joint> has no name attribute")
    where = f"joint {name!r}"
    jtype = _joint_type(el, where)
    parent_el, child_el = el.find("parent"), el.find("child")
    parent = parent_el.get("link") if parent_el is not None else None
    child = child_el.get("link") if child_el is not None else None
    if not parent or not child:
        raise URDFError(f"{where} needs <parent link=…> and <child link=…>")
    origin = el.find("origin")
    xyz = _floats(
        origin.get("xyz") if origin is not None else None, 3, f"{where} <origin xyz>", (0.0,) * 3, MAX_LENGTH
    )
    rpy = _floats(
        origin.get("rpy") if origin is not None else None, 3, f"{where} <origin rpy>", (0.0,) * 3, MAX_ANGLE
    )
    axis = _parse_axis(el, jtype, where, notes)
    lower, upper, effort, velocity = _parse_limit(el, jtype, where, notes)
    mimic = _parse_mimic(el, jtype, where)
    return JointSpec(name, jtype, parent, child, xyz, rpy, axis, lower, upper, effort, velocity, mimic)


def _lock(joint: JointSpec, value: float) -> JointSpec:
    """Fold the joint's motion at ``value`` into its origin and make it fixed."""
    if not np.isfinite(value):
        raise URDFError(f"joint {joint.name!r}: lock value must be finite")
    bound = MAX_LENGTH if joint.type == "prismatic" else MAX_ANGLE
    if abs(value) > bound:
        raise URDFError(f"joint {joint.name!r}: lock value must be within ±{bound:g}, got {value:g}")
    if joint.lower is not None and not (joint.lower - 1e-12 <= value <= joint.upper + 1e-12):
        raise URDFError(
            f"joint {joint.name!r}: lock value {value} outside its limits [{joint.lower}, {joint.upper}]"
        )
    axis = np.asarray(joint.axis)
    if joint.type == "prismatic":
        motion = Pose(np.eye(3), value * axis)
    else:
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(value) * K + (1 - np.cos(value)) * K @ K  # Rodrigues
        motion = Pose(R, np.zeros(3))
    # T_parent_child = T_origin . T_motion(value): the locked joint's new, fixed origin.
    locked = Pose.from_xyz_rpy(joint.xyz, joint.rpy) @ motion
    rpy = matrix_to_rpy(locked.R)
    err = float(np.max(np.abs(rpy_to_matrix(rpy) - locked.R)))
    if not err <= _LOCK_ROTATION_TOL:  # absolute, no rtol: the canonical origin must be this one
        raise URDFError(
            f"joint {joint.name!r}: could not represent the locked origin as rpy "
            f"(rotation off by {err:.3g} > {_LOCK_ROTATION_TOL:g})"
        )
    return JointSpec(
        joint.name,
        "fixed",
        joint.parent,
        joint.child,
        tuple(float(x) for x in locked.p),
        tuple(float(x) for x in rpy),
        joint.axis,
    )


def _num(x: float) -> str:
    return repr(float(x))


#: What an XML attribute value escapes (besides its quote): the markup characters, then the
#: whitespace that attribute-value normalisation would turn into spaces.
_ATTRIBUTE_ESCAPES = (
    ("&", "&amp;"),
    (">", "&gt;"),
    ("<", "&lt;"),
    ("\n", "&#10;"),
    ("\r", "&#13;"),
    ("\t", "&#9;"),
)


def quoteattr(text: str) -> str:
    """``text`` as a quoted XML attribute value: what :func:`xml.sax.saxutils.quoteattr` gives.

    Written here because importing :mod:`xml.sax.saxutils` imports urllib.request, http.client and
    ssl (about 10 ms of every command's start-up) for one small function. Double quotes, unless the
    value holds one and no single quote; with both, the double ones become ``&quot;``.
    """
    for char, entity in _ATTRIBUTE_ESCAPES:
        text = text.replace(char, entity)
    if '"' not in text:
        return f'"{text}"'
    if "'" not in text:
        return f"'{text}'"
    return '"' + text.replace('"', "&quot;") + '"'


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _write(name: str, links: list[LinkSpec], joints: list[JointSpec]) -> str:
    out = [f"<robot name={quoteattr(name)}>"]
    for link in links:
        if link.inertial is None:
            out.append(f"  <link name={quoteattr(link.name)}/>")
            continue
        i = link.inertial
        out.append(f"  <link name={quoteattr(link.name)}>")
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{_vec(i.xyz)}" rpy="{_vec(i.rpy)}"/>')
        out.append(f'      <mass value="{_num(i.mass)}"/>')
        attrs = " ".join(
            f'{k}="{_num(v)}"' for k, v in zip(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), i.inertia)
        )
        out.append(f"      <inertia {attrs}/>")
        out.append("    </inertial>")
        out.append("  </link>")
    for j in joints:
        out.append(f"  <joint name={quoteattr(j.name)} type={quoteattr(j.type)}>")
        out.append(f"    <parent link={quoteattr(j.parent)}/>")
        out.append(f"    <child link={quoteattr(j.child)}/>")
        out.append(f'    <origin xyz="{_vec(j.xyz)}" rpy="{_vec(j.rpy)}"/>')
        if j.moving:
            out.append(f'    <axis xyz="{_vec(j.axis)}"/>')
            attrs = [f'effort="{_num(j.effort or 0.0)}"', f'velocity="{_num(j.velocity or 0.0)}"']
            if j.type != "continuous" and j.lower is not None:
                attrs += [f'lower="{_num(j.lower)}"', f'upper="{_num(j.upper)}"']
            out.append(f"    <limit {' '.join(attrs)}/>")
            if j.mimic is not None:
                m = j.mimic
                out.append(
                    f'    <mimic joint={quoteattr(m.joint)} multiplier="{_num(m.multiplier)}"'
                    f' offset="{_num(m.offset)}"/>'
                )
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _parse_elements(
    root_el: Element, source: str, limits: ParseLimits, notes: list[str]
) -> tuple[dict[str, LinkSpec], dict[str, JointSpec]]:
    """Links and joints by name, in document order; everything else is dropped."""
    links: dict[str, LinkSpec] = {}
    joints: dict[str, JointSpec] = {}
    for el in root_el:
        tag = _tag(el)
        if tag == "link":
            lname = _name(el.get("name"), "a link")
            if not lname:
                raise URDFError(f"{source}: a <link> has no name attribute")
            if lname in links:
                raise URDFError(f"{source}: link name {lname!r} is used twice")
            links[lname] = LinkSpec(lname, _parse_inertial(el.find("inertial"), f"link {lname!r}"))
            if len(links) > limits.max_links:
                raise URDFError(f"{source}: more than {limits.max_links} links")
        elif tag == "joint":
            joint = _parse_joint(el, notes)
            if joint.name in joints:
                raise URDFError(f"{source}: joint name {joint.name!r} is used twice")
            joints[joint.name] = joint
            if len(joints) > limits.max_links:
                raise URDFError(f"{source}: more than {limits.max_links} joints")
        # Everything else (material, transmission, gazebo, sensors) is dropped.
    if not links:
        raise URDFError(f"{source}: the URDF has no <link>")
    return links, joints


def _tree(
    links: Mapping[str, LinkSpec], joints: Mapping[str, JointSpec], source: str
) -> tuple[str, dict[str, list[str]]]:
    """The root link and each link's child joints (sorted by name); refuses a non-tree."""
    parent_of: dict[str, str] = {}
    children: dict[str, list[str]] = {name_: [] for name_ in links}
    for j in joints.values():
        for role, lname in (("parent", j.parent), ("child", j.child)):
            if lname not in links:
                raise URDFError(f"joint {j.name!r} names {role} link {lname!r}, which is not defined")
        if j.parent == j.child:
            raise URDFError(f"joint {j.name!r} connects link {j.parent!r} to itself")
        if j.child in parent_of:
            raise URDFError(
                f"link {j.child!r} has two parent joints ({parent_of[j.child]!r} and {j.name!r}); "
                "a URDF is a tree"
            )
        parent_of[j.child] = j.name
        children[j.parent].append(j.name)
    roots = [lname for lname in links if lname not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise URDFError(f"{source}: every link has a parent, so the joints form a loop")
        raise URDFError(f"{source}: {len(roots)} root links ({', '.join(roots[:6])}); a URDF has one")
    for kids in children.values():
        kids.sort()
    return roots[0], children


def _depth_first(
    root: str,
    children: Mapping[str, list[str]],
    joints: Mapping[str, JointSpec],
    links: Mapping[str, LinkSpec],
    limits: ParseLimits,
    source: str,
) -> tuple[list[str], list[str]]:
    """Joint and link names in depth-first order from the root, children by joint name.

    The order in which urdfdom (a std::map of joints) hands them to Pinocchio, hence Pinocchio's
    joint order. Iterative, under the depth cap.
    """
    order: list[str] = []
    link_order: list[str] = [root]
    stack: list[tuple[str, int]] = [(jn, 1) for jn in reversed(children[root])]
    while stack:
        jn, depth = stack.pop()
        if depth > limits.max_depth:
            raise URDFError(f"{source}: kinematic chain deeper than {limits.max_depth} joints")
        order.append(jn)
        child = joints[jn].child
        link_order.append(child)
        stack.extend((c, depth + 1) for c in reversed(children[child]))
    if len(link_order) != len(links):
        lost = [lname for lname in links if lname not in set(link_order)]
        raise URDFError(f"links not connected to root {root!r}: {', '.join(lost[:6])} (a loop?)")
    return order, link_order


def _check_mimics(joints: Mapping[str, JointSpec]) -> None:
    """Each mimic joint follows an existing, moving, non-mimic joint of a compatible type."""
    for j in joints.values():
        if j.mimic is None:
            continue
        primary = joints.get(j.mimic.joint)
        if primary is None:
            raise URDFError(f"joint {j.name!r} mimics {j.mimic.joint!r}, which is not defined")
        if not primary.moving:
            raise URDFError(f"joint {j.name!r} mimics fixed joint {primary.name!r}")
        if primary.mimic is not None:
            raise URDFError(f"joint {j.name!r} mimics {primary.name!r}, itself a mimic joint")
        if (primary.type == "prismatic") != (j.type == "prismatic"):
            raise URDFError(f"joint {j.name!r} ({j.type}) mimics {primary.name!r} ({primary.type})")
        if "continuous" in (primary.type, j.type):
            raise UnsupportedModelError(
                f"joint {j.name!r}: a mimic relation involving a continuous joint is not supported"
            )


def _apply_locks(joints: dict[str, JointSpec], lock: Mapping[str, float] | None, notes: list[str]) -> None:
    """Lock the named joints (and the mimic joints of locked primaries) in ``joints``, in place."""
    lock = dict(lock or {})
    for jn in lock:
        if jn not in joints:
            movable = [j.name for j in joints.values() if j.moving and j.mimic is None]
            raise URDFError(f"cannot lock unknown joint {jn!r}; joints: {', '.join(movable)}")
        if not joints[jn].moving:
            raise URDFError(f"cannot lock joint {jn!r}: it is already fixed")
        if joints[jn].mimic is not None and joints[jn].mimic.joint not in lock:
            raise URDFError(
                f"cannot lock mimic joint {jn!r} alone; lock its primary {joints[jn].mimic.joint!r}"
            )
    for j in joints.values():  # a mimic joint follows its locked primary
        if j.mimic is not None and j.mimic.joint in lock:
            lock[j.name] = j.mimic.multiplier * float(lock[j.mimic.joint]) + j.mimic.offset
    for jn, value in lock.items():
        joints[jn] = _lock(joints[jn], float(value))
    if lock:
        notes.append("locked joints: " + ", ".join(f"{k}={float(v):g}" for k, v in lock.items()))


def _check_mimic_order(ordered: list[JointSpec]) -> None:
    """Pinocchio needs a mimic joint's primary earlier in its depth-first joint order."""
    position = {j.name: k for k, j in enumerate(ordered)}
    for j in ordered:
        if j.moving and j.mimic is not None and position[j.mimic.joint] > position[j.name]:
            raise UnsupportedModelError(
                f"joint {j.name!r} mimics {j.mimic.joint!r}, which comes later in Pinocchio's depth-first "
                f"joint order; Pinocchio needs the mimicked joint first. Lock {j.mimic.joint!r} to analyse "
                "this model (Python: jacserve.load(path, lock={...}))"
            )


def canonicalize(
    text: str | bytes,
    *,
    source: str = "URDF",
    lock: Mapping[str, float] | None = None,
    limits: ParseLimits | None = None,
) -> CanonicalURDF:
    """Validate a URDF and return its canonical form.

    Args:
        text: the URDF document (untrusted).
        source: how to name the document in error messages (a path or model name).
        lock: joints to lock, name -> value [rad or m]; each becomes a fixed joint.
        limits: size, link-count and depth caps (defaults: :class:`ParseLimits`).

    Raises:
        URDFError: malformed, unsafe or structurally invalid input (the message names the element).
        UnsupportedModelError: a floating or planar joint.
    """
    limits = limits or ParseLimits()
    root_el = _parse_xml(text, limits, source)
    notes: list[str] = []
    name = _name((root_el.get("name") or "").strip(), "the robot")
    if not name:  # urdfdom (hence ROS and Pinocchio's own parser) refuses it too
        raise URDFError(f'{source}: the <robot> element has no name; write <robot name="…">')
    links, joints = _parse_elements(root_el, source, limits, notes)
    for jn, j in joints.items():
        if jn in links:
            notes.append(
                f"joint {jn!r} has the name of a link: frame {jn!r} is the link's; the joint's frame "
                f"is that of its child link {j.child!r}"
            )
    root, children = _tree(links, joints, source)
    order, link_order = _depth_first(root, children, joints, links, limits, source)
    _check_mimics(joints)
    _apply_locks(joints, lock, notes)
    ordered = [joints[jn] for jn in order]
    _check_mimic_order(ordered)
    ordered_links = [links[lname] for lname in link_order]
    xml = _write(name, ordered_links, ordered)
    return CanonicalURDF(name, root, tuple(ordered_links), tuple(ordered), xml, tuple(notes))

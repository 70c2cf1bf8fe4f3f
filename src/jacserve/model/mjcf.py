"""MJCF models: MuJoCo's kinematic tree, compiled by MuJoCo's rules, as jacserve's canonical URDF.

An MJCF file (MuJoCo's XML) is read here, not by Pinocchio's MJCF reader: Pinocchio 4.1's
``buildModelFromMJCF`` places a jointless top body that is rotated and offset at the world
origin, drops every body inside a ``<frame>``, ignores ``<include>`` and merges the joints of one
body into a composite joint. jacserve instead computes each body's and site's placement and each
joint's anchor and axis the way MuJoCo's compiler and ``mj_kinematics`` do, and writes the result
as a URDF that :func:`jacserve.model.urdf.canonicalize` audits with the URDF's own checks and
caps; Pinocchio (and the native reimplementation) then build that canonical URDF, as for any
URDF. The tests compare the result with MuJoCo itself (``mj_jacBody``, ``mj_jacSite``).

What is read, as MuJoCo reads it:

* ``<compiler angle>`` (``degree``, MuJoCo's default, or ``radian``: for ``euler``,
  ``axisangle``, hinge ``range`` and ``ref``), ``eulerseq`` (lower case: rotating axes, upper
  case: fixed axes), ``autolimits``; ``<include>`` (expanded under the model's folder,
  :mod:`jacserve.model.mjcf_source`);
* ``<default>`` classes, nested, with ``class`` and ``childclass`` (on bodies and frames), for
  joints and sites;
* body, site, frame and inertial placements: ``pos`` and one of ``quat``, ``axisangle``,
  ``xyaxes``, ``zaxis``, ``euler``; ``<frame>`` elements (compiled away, as in MuJoCo);
* ``hinge`` and ``slide`` joints with ``pos``, ``axis``, ``range``, ``limited``, ``ref``, several
  per body (applied in order, each about its own anchor); ``ref`` is folded into the placement, so
  jacserve's q of a joint is MuJoCo's ``qpos`` of it;
* ``<inertial>`` (``pos``, orientation, ``mass``, ``diaginertia`` or ``fullinertia``).

Refused in one line: ``ball`` and ``free`` joints (and ``<freejoint>``), ``coordinate="global"``,
``fromto`` on a site, ``<composite>``, ``<flexcomp>``, ``<replicate>``, ``<attach>``, joints
outside a body, unknown elements of the body tree, names shared between bodies, joints and sites.
Geometry, cameras, lights, actuators, sensors, tendons and equality constraints are dropped (none
changes ``mj_jac``); a note names each ``<equality><joint>`` coupling (both joints stay columns, as
in MuJoCo's ``qpos``: no mimic is made) and an ``<option gravity>`` other than jacserve's default.

The URDF: the world body is the root link ``world`` ({0}); each body is a link of its name, joined
to its parent by its joints — one URDF joint per MJCF joint, named as it is; a joint whose anchor
is off the body origin gets a link of its own name at the anchor — or, with none, by a fixed joint
of the body's name; each site is a link of its name on a fixed joint of its name. The frames a user
may choose are thus the bodies, the sites and the joints. An unnamed body, joint or site is
named by its kind and MuJoCo id (``body3``, ``joint0``, ``site1``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.etree.ElementTree import Element

import numpy as np

from ..core.errors import MJCFError, UnsupportedModelError
from ..core.spatial import matrix_to_rpy
from . import mjcf_source
from .urdf import MAX_ANGLE, MAX_LENGTH, MAX_PHYSICAL, CanonicalURDF, ParseLimits, canonicalize, quoteattr

__all__ = ["canonicalize_mjcf", "is_mjcf"]

is_mjcf = mjcf_source.is_mjcf

_ORIENTATIONS = {"quat": 4, "axisangle": 4, "xyaxes": 6, "zaxis": 3, "euler": 3}
_TOP_LEVEL = {
    "compiler", "option", "size", "visual", "statistic", "default", "custom", "extension", "asset",
    "worldbody", "contact", "equality", "tendon", "actuator", "sensor", "keyframe", "deformable",
}  # fmt: skip
_IGNORED = {"geom", "camera", "light", "plugin"}
_REFUSED = {"composite", "flexcomp", "replicate", "attach"}
#: Notes :func:`canonicalize` writes about the generated URDF's own spelling, not about the model.
#: Most characters of a name quoted in a message (a name may be megabytes long).
_LABEL_CHARS = 60
_URDF_NOTES = ("has the name of a link", "no <limit>, treated", "lower = upper = 0")


@dataclass(frozen=True)
class _Compiler:
    """The ``<compiler>`` settings that change kinematics."""

    degree: bool = True
    eulerseq: str = "xyz"
    autolimits: bool = True
    inertia_from_geom: str = "auto"


@dataclass
class _Joint:
    """One MJCF hinge or slide joint (``pos`` [m], ``axis`` unit, both in the body frame)."""

    name: str | None
    type: str  # hinge | slide
    pos: np.ndarray
    axis: np.ndarray
    ref: float  # [rad or m]
    limits: tuple[float, float] | None


@dataclass
class _Item:
    """A body or a site: its placement in its parent body's frame, and what hangs on it."""

    kind: str  # body | site
    name: str | None
    parent: int  # index of the parent body in the body list (0: the world)
    R: np.ndarray
    p: np.ndarray
    joints: list[_Joint] = field(default_factory=list)
    inertial: str = ""  # the URDF <inertial> element, or ""
    geoms: bool = False


@dataclass
class _Context:
    """Where the children of a body or frame go: the body (index), their pose in its frame, the class."""

    body: int
    R: np.ndarray
    p: np.ndarray
    cls: str


def _label(name: str) -> str:
    """A name as messages quote it: its repr, cut to :data:`_LABEL_CHARS` characters."""
    return repr(name) if len(name) <= _LABEL_CHARS else f"{name[:_LABEL_CHARS]!r}…"


def _vector(text: str | None, n: int, where: str, bound: float) -> np.ndarray | None:
    if text is None:
        return None
    try:
        values = np.array([float(t) for t in text.split()])
    except ValueError:
        values = np.array([])
    if values.size != n or not np.all(np.isfinite(values)):
        raise MJCFError(f"{where} must be {n} finite numbers, got {text.strip()[:60]!r}")
    if np.any(np.abs(values) > bound):
        raise MJCFError(f"{where} must be within ±{bound:g}, got {text.strip()[:60]!r}")
    return values


def _unit(v: np.ndarray, where: str) -> np.ndarray:
    largest = float(np.max(np.abs(v)))
    if largest < 1e-12:
        raise MJCFError(f"{where} is a zero vector; it needs a direction")
    v = v / largest
    return v / float(np.linalg.norm(v))


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    half = 0.5 * angle
    return _quat_matrix(np.r_[np.cos(half), np.sin(half) * axis])


def _rotation(kind: str, v: np.ndarray, compiler: _Compiler, where: str) -> np.ndarray:
    """The rotation an MJCF orientation attribute means (MuJoCo's compiler rules)."""
    scale = np.pi / 180.0 if compiler.degree else 1.0
    if kind == "quat":
        return _quat_matrix(_unit(v, f"{where} quat"))
    if kind == "axisangle":
        return _axis_rotation(_unit(v[:3], f"{where} axisangle axis"), v[3] * scale)
    if kind == "xyaxes":
        x = _unit(v[:3], f"{where} xyaxes x axis")
        y = v[3:] - x * float(x @ v[3:])
        y = _unit(y, f"{where} xyaxes y axis (orthogonalised to x)")
        return np.column_stack([x, y, np.cross(x, y)])
    if kind == "zaxis":
        z = _unit(v, f"{where} zaxis")
        cross = np.cross([0.0, 0.0, 1.0], z)
        s = float(np.linalg.norm(cross))
        axis = cross / s if s >= 1e-10 else np.array([1.0, 0.0, 0.0])
        return _axis_rotation(axis, float(np.arctan2(s, z[2])))
    R = np.eye(3)  # euler: one rotation per letter, rotating axes (post) or fixed axes (pre)
    for letter, angle in zip(compiler.eulerseq, v * scale):
        step = _axis_rotation(np.eye(3)["xyz".index(letter.lower())], angle)
        R = R @ step if letter.islower() else step @ R
    return R


class _Reader:
    """Walks one MJCF tree and collects its bodies, joints and sites (MuJoCo's compile order)."""

    def __init__(self, root: Element, source: str, limits: ParseLimits) -> None:
        self.root, self.source, self.limits = root, source, limits
        self.compiler = self._compiler()
        self.classes = self._defaults()
        self.bodies: list[_Item] = [_Item("body", "world", -1, np.eye(3), np.zeros(3))]
        self.sites: list[tuple[int, int, _Item]] = []  # (body, order, site): MuJoCo numbers sites by body
        self.notes: list[str] = []
        self.count = 0  # bodies, frames, sites and joints read so far (the cap is limits.max_links)

    # ------------------------------------------------------------------ settings
    def _compiler(self) -> _Compiler:
        settings: dict[str, str] = {}
        for el in self.root.iter("compiler"):
            settings.update(el.attrib)
        angle = settings.get("angle", "degree")
        if angle not in ("degree", "radian"):
            raise MJCFError(f"{self.source}: <compiler angle={_label(angle)}>; valid: degree, radian")
        if settings.get("coordinate", "local") != "local":
            raise MJCFError(
                f"{self.source}: <compiler coordinate={_label(settings['coordinate'])}> is not read "
                "(MuJoCo 3 removed global coordinates); write local coordinates"
            )
        seq = settings.get("eulerseq", "xyz")
        if len(seq) != 3 or any(c not in "xyzXYZ" for c in seq):
            raise MJCFError(f"{self.source}: <compiler eulerseq={_label(seq)}>: three letters of xyzXYZ")
        flags = {}
        for key, default in (("autolimits", "true"), ("inertiafromgeom", "auto")):
            flags[key] = settings.get(key, default)
        if flags["autolimits"] not in ("true", "false"):
            raise MJCFError(
                f"{self.source}: <compiler autolimits={_label(flags['autolimits'])}>; valid: true, false"
            )
        return _Compiler(angle == "degree", seq, flags["autolimits"] == "true", flags["inertiafromgeom"])

    def _defaults(self) -> dict[str, tuple[str | None, dict[str, dict[str, str]]]]:
        """Class name -> (parent class, element tag -> the attributes the class itself sets).

        Inheritance is resolved at each look-up (:meth:`_lookup`), never by copying a parent's
        attributes into each child: copying made many classes under one default with many
        attributes cost classes × attributes in time and memory (minutes and gigabytes for a
        1 MB upload).
        """
        classes: dict[str, tuple[str | None, dict[str, dict[str, str]]]] = {"main": (None, {})}
        stack = [(el, None, 1) for el in self.root if el.tag == "default"]
        while stack:
            el, parent, depth = stack.pop()
            if depth > self.limits.max_depth:
                raise MJCFError(
                    f"{self.source}: <default> classes nested deeper than {self.limits.max_depth}"
                )
            name = "main" if depth == 1 else el.get("class")  # the top level is MuJoCo's class "main"
            if name is None:
                raise MJCFError(f"{self.source}: a nested <default> has no class attribute")
            if depth > 1 and name in classes:
                raise MJCFError(f"{self.source}: default class {_label(name)} is defined twice")
            own = classes["main"][1] if depth == 1 else {}
            for child in el:
                if child.tag != "default":
                    own.setdefault(child.tag, {}).update(child.attrib)
            if depth > 1:
                classes[name] = (parent, own)
            elif el.get("class", "main") != "main":
                classes[el.get("class")] = (None, own)
            stack.extend((c, name, depth + 1) for c in el if c.tag == "default")
        return classes

    def _lookup(self, cls: str, tag: str, key: str) -> str | None:
        """The value class ``cls`` gives ``key`` of ``<tag>``: its own, else its nearest ancestor's."""
        name: str | None = cls
        while name is not None:
            parent, own = self.classes[name]
            value = own.get(tag, {}).get(key)
            if value is not None:
                return value
            name = parent
        return None

    def _class(self, el: Element, inherited: str) -> str:
        cls = el.get("class", inherited)
        if cls not in self.classes:
            raise MJCFError(
                f"{self.source}: <{el.tag}> names default class {_label(cls)}, which is not defined"
            )
        return cls

    def _attr(self, el: Element, key: str, cls: str | None) -> str | None:
        value = el.get(key)
        if value is None and cls is not None:
            value = self._lookup(cls, el.tag, key)
        return value

    def _orientation(self, el: Element, cls: str | None) -> dict[str, str]:
        """The orientation attributes that place ``el``: its own, else its nearest class's that has one.

        MuJoCo's rule: an orientation written on the element, or in a class, replaces the one its
        parent class gives (a class's ``euler`` overrides an inherited ``quat``); two in one
        element or class are an error.
        """
        own = {k: el.get(k) for k in _ORIENTATIONS if el.get(k) is not None}
        name = cls
        while not own and name is not None:
            name, attrs = self.classes[name][0], self.classes[name][1].get(el.tag, {})
            own = {k: attrs[k] for k in _ORIENTATIONS if k in attrs}
        return own

    def _placement(self, el: Element, cls: str | None, where: str) -> tuple[np.ndarray, np.ndarray]:
        """``(R, p)`` of an element in its parent's frame: ``pos`` and one orientation attribute."""
        p = _vector(self._attr(el, "pos", cls), 3, f"{where} pos", MAX_LENGTH)
        own = self._orientation(el, cls)
        if len(own) > 1:
            raise MJCFError(f"{where} has {len(own)} orientations ({', '.join(own)}); MuJoCo takes one")
        R = np.eye(3)
        for kind, text in own.items():
            bound = MAX_ANGLE if kind in ("euler", "axisangle") else MAX_LENGTH
            v = _vector(text, _ORIENTATIONS[kind], f"{where} {kind}", bound)
            R = _rotation(kind, v, self.compiler, where)
        return R, np.zeros(3) if p is None else p

    # ------------------------------------------------------------------ the body tree
    def read(self) -> None:
        worlds = [el for el in self.root if el.tag == "worldbody"]
        for el in self.root:
            if el.tag not in _TOP_LEVEL:
                raise MJCFError(f"{self.source}: unknown element <{el.tag[:_LABEL_CHARS]}> in <mujoco>")
        stack = [(iter(w), _Context(0, np.eye(3), np.zeros(3), "main")) for w in reversed(worlds)]
        while stack:
            children, ctx = stack[-1]
            el = next(children, None)
            if el is None:
                stack.pop()
                continue
            if not isinstance(el.tag, str) or el.tag in ("joint", "freejoint", "inertial"):
                if ctx.body == 0 and isinstance(el.tag, str) and el.tag != "inertial":
                    raise MJCFError(f"{self.source}: a <{el.tag}> outside a body; joints belong to bodies")
                continue  # read with their body
            self._count(1)
            if len(stack) > self.limits.max_depth:
                raise MJCFError(f"{self.source}: bodies nested deeper than {self.limits.max_depth}")
            if el.tag == "body":
                stack.append((iter(el), self._body(el, ctx)))
            elif el.tag == "frame":
                stack.append((iter(el), self._frame(el, ctx)))
            elif el.tag == "site":
                self._site(el, ctx)
            elif el.tag == "geom":
                self.bodies[ctx.body].geoms = True
            elif el.tag in _REFUSED:
                raise MJCFError(
                    f"{self.source}: <{el.tag}> is not read by jacserve; expand it into plain bodies first"
                )
            elif el.tag not in _IGNORED:
                raise MJCFError(f"{self.source}: unknown element <{el.tag[:_LABEL_CHARS]}> in the body tree")

    def _count(self, more: int) -> None:
        """Count ``more`` bodies, frames, sites or joints (each a URDF link and joint) against the cap."""
        self.count += more
        if self.count > self.limits.max_links:
            raise MJCFError(
                f"{self.source}: more than {self.limits.max_links} bodies, frames, sites and joints"
            )

    def _frame(self, el: Element, ctx: _Context) -> _Context:
        for child in el:
            if child.tag in ("joint", "freejoint"):
                raise MJCFError(f"{self.source}: a <{child.tag}> inside a <frame>; joints belong to bodies")
        R, p = self._placement(el, None, f"<frame {_label(el.get('name'))}>" if el.get("name") else "<frame>")
        cls = el.get("childclass", ctx.cls)
        if cls not in self.classes:
            raise MJCFError(f"{self.source}: <frame> names childclass {_label(cls)}, which is not defined")
        return _Context(ctx.body, ctx.R @ R, ctx.R @ p + ctx.p, cls)

    def _body(self, el: Element, ctx: _Context) -> _Context:
        name = el.get("name")
        where = f"body {_label(name)}" if name else f"body {len(self.bodies)}"
        R, p = self._placement(el, None, where)
        cls = el.get("childclass", ctx.cls)
        if cls not in self.classes:
            raise MJCFError(f"{self.source}: {where} names childclass {_label(cls)}, which is not defined")
        body = _Item("body", name, ctx.body, ctx.R @ R, ctx.R @ p + ctx.p)
        self._count(sum(1 for child in el if child.tag in ("joint", "freejoint")))  # before reading them
        for child in el:
            if child.tag in ("joint", "freejoint"):
                body.joints.append(self._joint(child, cls, where))
            elif child.tag == "inertial":
                body.inertial = self._inertial(child, where)
        self.bodies.append(body)
        return _Context(len(self.bodies) - 1, np.eye(3), np.zeros(3), cls)

    def _joint(self, el: Element, cls: str, body: str) -> _Joint:
        name = el.get("name")
        where = f"joint {_label(name)}" if name else f"a joint of {body}"
        cls = self._class(el, cls)
        jtype = "free" if el.tag == "freejoint" else (self._attr(el, "type", cls) or "hinge")
        if jtype in ("free", "ball"):
            raise UnsupportedModelError(
                f"{where} is a {jtype} joint; jacserve analyses fixed-base arms with hinge and slide joints"
            )
        if jtype not in ("hinge", "slide"):
            raise MJCFError(
                f"{where} has unknown type {_label(jtype)}; valid types: hinge, slide, ball, free"
            )
        pos = _vector(self._attr(el, "pos", cls), 3, f"{where} pos", MAX_LENGTH)
        axis = _vector(self._attr(el, "axis", cls), 3, f"{where} axis", MAX_LENGTH)
        axis = _unit(np.array([0.0, 0.0, 1.0]) if axis is None else axis, f"{where} axis")
        scale = np.pi / 180.0 if (jtype == "hinge" and self.compiler.degree) else 1.0
        bound = MAX_ANGLE if jtype == "hinge" else MAX_LENGTH
        ref = _vector(self._attr(el, "ref", cls), 1, f"{where} ref", bound)
        ref_value = 0.0 if ref is None else float(ref[0]) * scale
        if ref_value != 0.0:
            self.notes.append(
                f"{where}: ref {ref_value:g} folded into its placement (q is MuJoCo's qpos of the joint)"
            )
        return _Joint(name, jtype, np.zeros(3) if pos is None else pos, axis, ref_value,
                      self._limits(el, cls, where, scale, bound))  # fmt: skip

    def _limits(self, el: Element, cls: str, where: str, scale: float, bound: float):
        text = self._attr(el, "range", cls)
        limited = self._attr(el, "limited", cls) or "auto"
        if limited not in ("true", "false", "auto"):
            raise MJCFError(f"{where} limited={_label(limited)}; valid: true, false, auto")
        if limited == "auto":
            if text is not None and not self.compiler.autolimits:
                raise MJCFError(
                    f'{where} has a range but no limited attribute, and <compiler autolimits="false">: '
                    'say limited="true" or "false"'
                )
            limited = "true" if text is not None else "false"
        if limited == "false":
            return None
        values = _vector(text or "0 0", 2, f"{where} range", bound) * scale
        if not values[0] < values[1]:
            raise MJCFError(
                f"{where} range [{values[0]:g}, {values[1]:g}]: the lower bound must be below the upper"
            )
        return float(values[0]), float(values[1])

    def _inertial(self, el: Element, where: str) -> str:
        where = f"{where} <inertial>"
        R, p = self._placement(el, None, where)
        mass = _vector(el.get("mass"), 1, f"{where} mass", MAX_PHYSICAL)
        if mass is None or mass[0] < 0:
            raise MJCFError(f"{where} needs a non-negative mass")
        diag = _vector(el.get("diaginertia"), 3, f"{where} diaginertia", MAX_PHYSICAL)
        full = _vector(el.get("fullinertia"), 6, f"{where} fullinertia", MAX_PHYSICAL)
        if (diag is None) == (full is None):
            raise MJCFError(f"{where} needs one of diaginertia or fullinertia")
        if full is not None:
            if any(el.get(k) is not None for k in _ORIENTATIONS):
                raise MJCFError(f"{where}: fullinertia takes no orientation (MuJoCo refuses it too)")
            ixx, iyy, izz, ixy, ixz, iyz = full
        else:
            (ixx, iyy, izz), ixy, ixz, iyz = diag, 0.0, 0.0, 0.0
        values = (ixx, ixy, ixz, iyy, iyz, izz)
        inertia = " ".join(
            f'{k}="{v!r}"' for k, v in zip(("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), map(float, values))
        )
        return (
            f'<inertial><origin xyz="{_vec(p)}" rpy="{_vec(matrix_to_rpy(R))}"/>'
            f'<mass value="{float(mass[0])!r}"/><inertia {inertia}/></inertial>'
        )

    def _site(self, el: Element, ctx: _Context) -> None:
        name = el.get("name")
        where = f"site {_label(name)}" if name else "a site"
        cls = self._class(el, ctx.cls)
        if self._attr(el, "fromto", cls) is not None:
            raise MJCFError(
                f"{where} is placed by fromto, which jacserve does not read; give pos and an orientation"
            )
        R, p = self._placement(el, cls, where)
        order = len(self.sites)
        self.sites.append((ctx.body, order, _Item("site", name, ctx.body, ctx.R @ R, ctx.R @ p + ctx.p)))


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _origin(R: np.ndarray, p: np.ndarray) -> str:
    return f'<origin xyz="{_vec(p)}" rpy="{_vec(matrix_to_rpy(R))}"/>'


def _names(reader: _Reader) -> tuple[list[str], list[list[str]], list[str]]:
    """Body, joint and site names, the unnamed ones by kind and MuJoCo id; refuses a shared name."""
    bodies = [b.name or f"body{k}" for k, b in enumerate(reader.bodies)]
    joints, k = [], 0
    for b in reader.bodies:
        joints.append([])
        for j in b.joints:
            joints[-1].append(j.name or f"joint{k}")
            k += 1
    sites = [s.name or f"site{k}" for k, (_, _, s) in enumerate(sorted(reader.sites, key=lambda t: t[:2]))]
    owner: dict[str, str] = {}
    for kind, names in (("body", bodies), ("joint", [j for js in joints for j in js]), ("site", sites)):
        for name in names:
            if name in owner:
                raise MJCFError(
                    f"{reader.source}: the name {_label(name)} is given to a {owner[name]} and a {kind}; "
                    "jacserve's frames are the bodies, joints and sites by name, so each name must be unique"
                )
            owner[name] = kind
    if (
        any(not j.name for b in reader.bodies for j in b.joints)
        or any(not b.name for b in reader.bodies[1:])
        or any(not s.name for *_, s in reader.sites)
    ):
        reader.notes.append(
            "unnamed bodies, joints and sites are named by kind and MuJoCo id (body3, joint0, site1)"
        )
    return bodies, joints, sites


def _urdf(reader: _Reader, robot: str) -> tuple[str, list[str]]:
    """The URDF text of the compiled tree, and the hinge/slide joint names in MuJoCo's qpos order."""
    bodies, joint_names, site_names = _names(reader)
    out = [f"<robot name={quoteattr(robot)}>", '<link name="world"/>']
    qpos_order: list[str] = []

    def joint(name, jtype, parent, child, R, p, axis=None, limits=None):
        out.append(f"<joint name={quoteattr(name)} type={quoteattr(jtype)}>")
        out.append(f"<parent link={quoteattr(parent)}/><child link={quoteattr(child)}/>{_origin(R, p)}")
        if axis is not None:
            out.append(f'<axis xyz="{_vec(axis)}"/>')
            bounds = f' lower="{limits[0]!r}" upper="{limits[1]!r}"' if limits else ""
            out.append(f'<limit effort="0" velocity="0"{bounds}/>')
        out.append("</joint>")

    for k, body in enumerate(reader.bodies[1:], start=1):
        name, parent = bodies[k], bodies[body.parent]
        out.append(f"<link name={quoteattr(name)}>{body.inertial}</link>")
        R, p = body.R, body.p  # the next URDF joint's origin in the parent link's frame
        if not body.joints:
            joint(name, "fixed", parent, name, R, p)
            continue
        for i, (j, jname) in enumerate(zip(body.joints, joint_names[k])):
            qpos_order.append(jname)
            last = i == len(body.joints) - 1
            child = name if last and not np.any(j.pos) else jname
            if child != name:
                out.append(f"<link name={quoteattr(jname)}/>")
            p = R @ j.pos + p  # the anchor
            if j.type == "hinge":  # T(pos) Rot(axis, q - ref) = [T(pos) Rot(axis, -ref)] Rot(axis, q)
                R = R @ _axis_rotation(j.axis, -j.ref)
                jtype = "revolute" if j.limits else "continuous"
            else:  # T(axis (q - ref)) = T(-ref axis) T(q axis)
                p = p - j.ref * (R @ j.axis)
                jtype = "prismatic"
            joint(jname, jtype, parent, child, R, p, j.axis, j.limits)
            parent, R, p = child, np.eye(3), -j.pos  # back from the anchor to the body origin
        if parent != name:
            joint(name, "fixed", parent, name, R, p)
    for k, (_, _, site) in enumerate(sorted(reader.sites, key=lambda t: t[:2])):
        out.append(f"<link name={quoteattr(site_names[k])}/>")
        joint(site_names[k], "fixed", bodies[site.parent], site_names[k], site.R, site.p)
    out.append("</robot>")
    return "\n".join(out) + "\n", qpos_order


def _mass_notes(reader: _Reader) -> None:
    if reader.compiler.inertia_from_geom == "false":
        return
    guessed = [
        b.name or f"body{k}"
        for k, b in enumerate(reader.bodies)
        if k and b.geoms and (not b.inertial or reader.compiler.inertia_from_geom == "true")
    ]
    if guessed:
        shown = ", ".join(guessed[:4]) + (", …" if len(guessed) > 4 else "")
        reader.notes.append(
            f"the inertia MuJoCo infers from geoms is not read (bodies {shown}): masses and gravity torques "
            "count the <inertial> elements only"
        )


def _equality_notes(root: Element, reader: _Reader) -> None:
    """Say which equality constraints are not applied, naming each coupling of joints.

    MuJoCo keeps both joints of an ``<equality><joint>`` in ``qpos`` and ``mj_jacSite`` gives a
    column for each; jacserve does the same and makes no URDF mimic of it, which would drop a
    column MuJoCo has.
    """
    constraints = [c for el in root if el.tag == "equality" for c in el if isinstance(c.tag, str)]
    if not constraints:
        return
    couplings = [c for c in constraints if c.tag == "joint"]
    for c in couplings[:4]:
        first, second = _label(c.get("joint1") or "?"), _label(c.get("joint2") or "")
        what = f"couples joint {first} to joint {second}" if c.get("joint2") else f"holds joint {first}"
        reader.notes.append(
            f"<equality><joint> {what}: not applied; jacserve keeps each joint a column of its own, "
            "as MuJoCo's qpos and mj_jacSite do (no mimic is made); to hold one at a value, lock it "
            "(jacserve.load(..., lock=...), the service's lock field)"
        )
    if len(couplings) > 4:
        reader.notes.append(f"… and {len(couplings) - 4} more <equality><joint> couplings, not applied")
    others = len(constraints) - len(couplings)
    if others:
        reader.notes.append(
            f"{others} other equality constraint(s) (weld, connect, tendon, flex) not applied: "
            "they are not kinematics (mj_jacSite ignores them too)"
        )


def _gravity_note(root: Element, reader: _Reader) -> None:
    """Say so when ``<option gravity>`` is not jacserve's default gravity (it is not read)."""
    values = [el.get("gravity") for el in root if el.tag == "option" and el.get("gravity") is not None]
    if not values:
        return
    g = _vector(values[-1], 3, f"{reader.source}: <option> gravity", MAX_PHYSICAL)
    if np.max(np.abs(g - np.array([0.0, 0.0, -9.81]))) > 1e-12:
        reader.notes.append(
            f'<option gravity="{values[-1].strip()[:60]}"> is not read: gravity torques use '
            "--gravity-vector (default 0,0,-9.81 m/s²); pass it to match MuJoCo's"
        )


def canonicalize_mjcf(
    text: str | bytes,
    *,
    source: str = "MJCF",
    folder: Path | None = None,
    lock: Mapping[str, float] | None = None,
    limits: ParseLimits | None = None,
) -> CanonicalURDF:
    """An MJCF model as jacserve's canonical URDF (see the module docstring).

    Args:
        text: the MJCF document (untrusted).
        source: how to name it in messages (a path or a model name).
        folder: the folder its includes and assets may lie under (the file's own); ``None`` for an
            upload, which may reference no file.
        lock: joints to lock, name -> value [rad or m, MuJoCo's qpos].
        limits: the caps (bytes, bodies and sites, depth), as for a URDF.

    Raises:
        MJCFError: unsafe, malformed, out-of-folder or not read exactly (one line).
        UnsupportedModelError: a ball or free joint.
    """
    limits = limits or ParseLimits()
    root = mjcf_source.parse(text, source=source, folder=folder, limits=limits)
    reader = _Reader(root, source, limits)
    reader.read()
    _equality_notes(root, reader)
    _gravity_note(root, reader)
    _mass_notes(reader)
    robot = (root.get("model") or "").strip() or (Path(source).stem if folder is not None else "mjcf")
    urdf_text, qpos_order = _urdf(reader, robot)
    canonical = canonicalize(urdf_text, source=source, lock=lock, limits=limits)
    order = [j.name for j in canonical.joints if j.moving]
    if [n for n in qpos_order if n in order] != order:
        reader.notes.append(
            "the joint order (depth first, siblings by name) differs from MuJoCo's qpos order "
            f"({', '.join(qpos_order[:8])}{', …' if len(qpos_order) > 8 else ''}): map q by joint name"
        )
    kept = [n for n in canonical.notes if not any(s in n for s in _URDF_NOTES)]
    return replace(canonical, notes=tuple(reader.notes + kept))

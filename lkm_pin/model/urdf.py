"""URDF of a lattice knot manipulator: an open tree plus a closure element.

A closed chain has no URDF of its own, so the loop is cut at one joint.

* The **root** is the fixed link f; its frame is the fixed frame at joint A.
* **Branch 1** runs forward from the fixed link through joints f, f+1, ...,
  up to and including the cut joint k, whose child is a *ghost* of link k+1
  (a copy with no geometry that holds half of link k+1's inertia).
* **Branch 2** runs backward through joints f-1, f-2, ..., k+1 and ends at the
  real link k+1. A backward joint i has parent link i+1 and child link i, and
  its URDF axis is minus the home axis: turning link i about -s by q is the
  same as turning link i+1 about s by q relative to link i, so every URDF
  joint position equals the loop angle q_i of the paper's convention.
* The **closure** is a 6D weld between the ghost of link k+1 and the real
  link k+1, at joint k. It travels in the file as the extension element
  ``<lkm:loop>`` (namespace :data:`NAMESPACE`), which URDF parsers skip and
  :func:`read_loop` reads back, together with the joints' loop order, the
  active set, the fixed and end-effector links and the geometry options.

Every link frame is parallel to the fixed frame at home and sits at its tree
parent joint (the root at the origin), so joint origins are differences of
lattice vertices and carry no rotation. Links carry a cylinder along their
stick (visual and collision), a sphere at the joint they own (red if active),
and their inertial (:mod:`lkm_pin.model.mass`: the solid stick, point masses at
joints, the payload); the ghost and the real closed link hold half of that
link's inertial each. The ``<lkm:loop>`` element records the mass model's
length unit, density, joint masses and payload.

Joints without limits are URDF ``continuous`` joints; joints with limits are
``revolute`` joints whose ``<limit>`` holds the bounds [rad].

A file read back is held to that: :func:`read_loop` and :func:`read_tree`
check the closure element, the links, joints, shapes and every number in the
XML itself, before any URDF parser sees the text (a mesh or any other file
reference is rejected there, so no parser opens a file);
:func:`check_geometry` compares each link's shapes and inertial with the
knot that the parsed joints describe. The parsers are given the document as
checked (:attr:`TreeSpec.text`).
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import URDFError
from ..inputs import DECIMAL
from ..knots import GEOMETRY_TOLERANCE, LatticeKnot
from .layout import TreeLayout, ghost_name, joint_name, link_name, sphere_joints
from .mass import MassModel, body_inertias

#: XML namespace of the closure extension element.
NAMESPACE = "urn:lkm-pin:loop:1"
ET.register_namespace("lkm", NAMESPACE)

ACTIVE_RGBA = (0.85, 0.1, 0.1, 1.0)
PASSIVE_RGBA = (0.75, 0.75, 0.78, 1.0)
STICK_RGBA = (0.25, 0.45, 0.75, 1.0)

_HALF_PI = math.pi / 2.0
#: Roll-pitch-yaw taking a URDF cylinder's z axis onto the lattice axis x, y or z.
_CYLINDER_RPY = ((0.0, _HALF_PI, 0.0), (-_HALF_PI, 0.0, 0.0), (0.0, 0.0, 0.0))


def _fmt(x: float) -> str:
    return repr(float(x) + 0.0)


def _vec(x: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(_fmt(v) for v in x)


def _origin(parent: ET.Element, xyz: NDArray[np.float64], rpy: Sequence[float] = (0, 0, 0)) -> None:
    ET.SubElement(parent, "origin", xyz=_vec(xyz), rpy=_vec(rpy))


def _material(parent: ET.Element, name: str, rgba: Sequence[float]) -> None:
    material = ET.SubElement(parent, "material", name=name)
    ET.SubElement(material, "color", rgba=_vec(rgba))


_INERTIA_ENTRIES: tuple[tuple[str, int, int], ...] = (
    ("ixx", 0, 0),
    ("ixy", 0, 1),
    ("ixz", 0, 2),
    ("iyy", 1, 1),
    ("iyz", 1, 2),
    ("izz", 2, 2),
)


def _inertial_element(link: ET.Element, inertia: pin.Inertia, origin: NDArray[np.float64]) -> None:
    """An ``<inertial>``: a fixed-frame inertia at home, in a link frame at ``origin``."""
    inertial = ET.SubElement(link, "inertial")
    _origin(inertial, inertia.lever - origin)
    ET.SubElement(inertial, "mass", value=_fmt(inertia.mass))
    matrix = inertia.inertia
    ET.SubElement(inertial, "inertia", {key: _fmt(matrix[r, c]) for key, r, c in _INERTIA_ENTRIES})


def build_urdf(
    knot: LatticeKnot,
    *,
    cut: int,
    fixed_link: int,
    end_effector_link: int,
    active: Sequence[int],
    joint_limits: NDArray[np.float64],
    link_radius: float,
    joint_radius: float,
    mass: MassModel,
    robot_name: str | None = None,
) -> str:
    """Emit the URDF text of a knot manipulator (see the module docstring).

    Args:
        knot: The lattice knot.
        cut: Loop index of the joint at which the loop is cut.
        fixed_link: Index of the fixed (root) link.
        end_effector_link: Index of the end-effector link (recorded in the closure element).
        active: Loop indices of the active joints (red spheres, recorded).
        joint_limits: (n, 2) lower and upper bounds per joint in loop order [rad];
            a row (-inf, inf) makes a continuous joint.
        link_radius: Radius of the stick cylinders [length].
        joint_radius: Radius of the joint spheres [length].
        mass: What the links weigh (:class:`~lkm_pin.model.mass.MassModel`): each
            link's inertial is its share of :func:`~lkm_pin.model.mass.body_inertias`.
        robot_name: The ``<robot name>`` (default: the knot's name or "lattice_knot").
    """
    n = knot.n
    layout = TreeLayout(n, fixed_link, cut)
    vertices = knot.vertices
    sticks = knot.sticks
    axes = knot.home_axes
    active_set = set(active)

    robot = ET.Element("robot", name=robot_name or knot.name or "lattice_knot")
    _material(robot, "stick", STICK_RGBA)
    _material(robot, "active_joint", ACTIVE_RGBA)
    _material(robot, "passive_joint", PASSIVE_RGBA)

    origins = layout.link_origins(vertices)
    spheres = sphere_joints(layout)
    bodies = body_inertias(knot, layout, end_effector_link, link_radius, mass)

    def add_link(k: int) -> None:
        link = ET.SubElement(robot, "link", name=link_name(k))
        stick = sticks[(k - 1) % n]
        length = float(np.linalg.norm(stick))
        axis = int(np.argmax(np.abs(stick)))
        centre = knot.vertices[(k - 1) % n] + 0.5 * stick - origins[k]
        _inertial_element(link, bodies[k], origins[k])
        for tag in ("visual", "collision"):
            element = ET.SubElement(link, tag, name=f"stick_{knot.link_name(k)}")
            _origin(element, centre, _CYLINDER_RPY[axis])
            geometry = ET.SubElement(element, "geometry")
            ET.SubElement(geometry, "cylinder", radius=_fmt(link_radius), length=_fmt(length))
            if tag == "visual":
                ET.SubElement(element, "material", name="stick")
        for joint in spheres[k]:
            for tag in ("visual", "collision"):
                element = ET.SubElement(link, tag, name=f"joint_{knot.labels[joint]}")
                _origin(element, vertices[joint] - origins[k])
                geometry = ET.SubElement(element, "geometry")
                ET.SubElement(geometry, "sphere", radius=_fmt(joint_radius))
                if tag == "visual":
                    material = "active_joint" if joint in active_set else "passive_joint"
                    ET.SubElement(element, "material", name=material)

    def add_joint(j: int, parent: str, child: str, parent_origin: NDArray[np.float64]) -> None:
        lower, upper = (float(x) for x in joint_limits[j])
        limited = math.isfinite(lower) and math.isfinite(upper)
        joint = ET.SubElement(
            robot,
            "joint",
            name=joint_name(knot.labels[j]),
            type="revolute" if limited else "continuous",
        )
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        _origin(joint, vertices[j] - parent_origin)
        sign = -1.0 if layout.is_reversed(j) else 1.0
        ET.SubElement(joint, "axis", xyz=_vec(sign * axes[j]))
        if limited:
            ET.SubElement(
                joint, "limit", lower=_fmt(lower), upper=_fmt(upper), effort="0.0", velocity="0.0"
            )

    add_link(fixed_link)
    for j in layout.forward:
        child = (j + 1) % n
        if j == cut:
            ghost = ET.SubElement(robot, "link", name=ghost_name(child))
            _inertial_element(ghost, bodies["ghost"], vertices[cut])
            add_joint(j, link_name(j), ghost_name(child), origins[j])
        else:
            add_link(child)
            add_joint(j, link_name(j), link_name(child), origins[j])
    for j in layout.backward:
        add_link(j)
        add_joint(j, link_name((j + 1) % n), link_name(j), origins[(j + 1) % n])

    closed = layout.closed_link
    loop = ET.SubElement(
        robot,
        f"{{{NAMESPACE}}}loop",
        knot=knot.name,
        fixed_link=str(fixed_link),
        end_effector_link=str(end_effector_link),
        active=" ".join(knot.labels[i] for i in sorted(active_set)),
        cut=knot.labels[cut],
        link_radius=_fmt(link_radius),
        joint_radius=_fmt(joint_radius),
        length_unit=_fmt(mass.length_unit),
        density=_fmt(mass.density),
        joint_masses=_vec(mass.joint_masses or (0.0,) * n),
        payload=_fmt(mass.payload),
    )
    if mass.payload_point is not None:
        loop.set("payload_point", _vec(mass.payload_point))
    for j in range(n):
        ET.SubElement(
            loop,
            f"{{{NAMESPACE}}}joint",
            label=knot.labels[j],
            name=joint_name(knot.labels[j]),
            reversed=str(layout.is_reversed(j)).lower(),
        )
    weld = ET.SubElement(loop, f"{{{NAMESPACE}}}weld", name="loop_closure", type="6D")
    ET.SubElement(
        weld,
        f"{{{NAMESPACE}}}frame1",
        link=ghost_name(closed),
        xyz=_vec(np.zeros(3)),
        rpy="0.0 0.0 0.0",
    )
    ET.SubElement(
        weld,
        f"{{{NAMESPACE}}}frame2",
        link=link_name(closed),
        xyz=_vec(vertices[cut] - origins[closed]),
        rpy="0.0 0.0 0.0",
    )
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


@dataclass(frozen=True)
class WeldFrame:
    """One side of the closure weld: a link and a placement in its frame."""

    link: str
    xyz: NDArray[np.float64]
    rpy: NDArray[np.float64]


@dataclass(frozen=True)
class LoopSpec:
    """What the ``<lkm:loop>`` element of a URDF says.

    Attributes:
        knot_name: Name of the knot.
        labels: Joint labels in loop order.
        joint_names: URDF joint names in loop order.
        reversed: Per joint in loop order, whether it belongs to branch 2.
        fixed_link: Index of the fixed link.
        end_effector_link: Index of the end-effector link.
        active: Labels of the active joints.
        cut: Label of the cut joint.
        frame1: The ghost side of the weld.
        frame2: The real side of the weld.
        weld_type: The weld's type attribute ("6D").
        link_radius: Stick radius [length].
        joint_radius: Joint sphere radius [length].
        mass: The mass model (length unit, density, joint masses, payload).
    """

    knot_name: str
    labels: tuple[str, ...]
    joint_names: tuple[str, ...]
    reversed: tuple[bool, ...]
    fixed_link: int
    end_effector_link: int
    active: tuple[str, ...]
    cut: str
    frame1: WeldFrame
    frame2: WeldFrame
    weld_type: str
    link_radius: float
    joint_radius: float
    mass: MassModel


#: Relative tolerance within which a file's radii, lengths, masses and inertias must
#: equal what :func:`build_urdf` writes for the knot the file describes.
VALUE_TOLERANCE = 1e-9

#: A decimal number (no nan, inf, hex, digit separators or surrounding white space).
_NUMBER = DECIMAL
#: A scalar attribute, and a vector attribute: numbers separated by spaces only, as
#: the URDF parser splits them.
_SCALAR = re.compile(_NUMBER)
_VECTOR = re.compile(f" *{_NUMBER}(?: +{_NUMBER})* *")

_LOOP = f"{{{NAMESPACE}}}loop"


def _numbers(text: str | None, count: int) -> NDArray[np.float64] | None:
    """``count`` finite decimal numbers (one without spaces, more separated by spaces), or None."""
    if text is None or not (_SCALAR if count == 1 else _VECTOR).fullmatch(text):
        return None
    values = [float(w) for w in text.split()]
    if len(values) != count:
        return None
    return np.array(values) if all(math.isfinite(v) for v in values) else None


def _read(
    element: ET.Element,
    attribute: str,
    count: int,
    where: str,
    *,
    default: Sequence[float] | None = None,
    hint: str = "",
) -> NDArray[np.float64]:
    """The numbers of an attribute (``default`` if it is absent and has one).

    Raises:
        URDFError: Naming ``where``, the attribute and its text, unless it holds
            exactly ``count`` finite numbers.
    """
    text = element.get(attribute)
    if text is None and default is not None:
        return np.array(default, dtype=float)
    values = _numbers(text, count)
    if values is None:
        what = "a finite number" if count == 1 else f"{count} finite numbers"
        what += f" ({hint})" if hint else ""
        if text is None:
            raise URDFError(f"{where} lacks the attribute {attribute!r}; expected {what}")
        raise URDFError(f"{where} has {attribute}={text!r}; expected {what}")
    return values


def _positive(element: ET.Element, attribute: str, where: str) -> float:
    text = element.get(attribute)
    values = _numbers(text, 1)
    if values is None or not values[0] > 0.0:
        if text is None:
            raise URDFError(f"{where} lacks the attribute {attribute!r}")
        raise URDFError(f"{where} has {attribute}={text!r}; expected a positive finite number")
    return float(values[0])


def _root(urdf_text: str) -> ET.Element:
    try:
        return ET.fromstring(urdf_text.encode())
    except UnicodeEncodeError as exc:
        raise URDFError(f"the URDF text is not valid Unicode: {exc.reason}") from None
    except ET.ParseError as exc:
        raise URDFError(f"not a valid XML document: {exc}") from None


def _tag(element: ET.Element) -> str:
    return element.tag.replace(f"{{{NAMESPACE}}}", "lkm:")


def read_loop(urdf_text: str) -> LoopSpec:
    """Read the closure element of a URDF written by :func:`build_urdf`.

    Every number must be finite (radii and density positive), every joint listed
    once with ``reversed`` either "true" or "false".

    Raises:
        URDFError: If the text is not XML or has no well-formed ``<lkm:loop>``.
    """
    root = _root(urdf_text)
    loops = root.findall(_LOOP)
    if len(loops) > 1:
        raise URDFError(f"the URDF has {len(loops)} <lkm:loop> elements; one is expected")
    if not loops:
        raise URDFError(
            f'the URDF has no <lkm:loop xmlns:lkm="{NAMESPACE}"> element: it describes an '
            "open tree only, not a closed lattice knot manipulator"
        )
    loop = loops[0]
    where = "the <lkm:loop> element"
    for attribute in ("fixed_link", "end_effector_link", "active", "cut"):
        if attribute not in loop.attrib:
            raise URDFError(f"{where} lacks the attribute {attribute!r}")
    joints = loop.findall(f"{{{NAMESPACE}}}joint")
    weld = loop.find(f"{{{NAMESPACE}}}weld")
    if weld is None or not joints:
        raise URDFError(f"{where} needs <lkm:joint> entries and an <lkm:weld>")
    entries = []
    for joint in joints:
        for attribute in ("label", "name", "reversed"):
            if attribute not in joint.attrib:
                raise URDFError(f"an <lkm:joint> entry lacks the attribute {attribute!r}")
        if joint.attrib["reversed"] not in ("true", "false"):
            raise URDFError(
                f"the <lkm:joint> entry {joint.attrib['label']!r} has "
                f"reversed={joint.attrib['reversed']!r}; expected 'true' or 'false'"
            )
        entries.append((joint.attrib["label"], joint.attrib["name"], joint.attrib["reversed"]))
    for column, what in ((0, "label"), (1, "name")):
        values = [entry[column] for entry in entries]
        repeated = sorted({v for v in values if values.count(v) > 1})
        if repeated:
            raise URDFError(f"{where} lists the joint {what} {repeated[0]!r} more than once")
    frames = []
    for tag in ("frame1", "frame2"):
        frame = weld.find(f"{{{NAMESPACE}}}{tag}")
        if frame is None or "link" not in frame.attrib:
            raise URDFError(f"the <lkm:weld> element needs an <lkm:{tag} link=...>")
        frames.append(
            WeldFrame(
                frame.attrib["link"],
                _read(frame, "xyz", 3, f"<lkm:{tag}>"),
                _read(frame, "rpy", 3, f"<lkm:{tag}>"),
            )
        )
    indices = []
    for attribute in ("fixed_link", "end_effector_link"):
        text = loop.attrib[attribute]
        if not re.fullmatch(r"\d+", text.strip()):
            raise URDFError(
                f"{where} has {attribute}={text!r}; expected a link index 0..{len(entries) - 1}"
            )
        indices.append(int(text))
    return LoopSpec(
        knot_name=loop.get("knot", ""),
        labels=tuple(entry[0] for entry in entries),
        joint_names=tuple(entry[1] for entry in entries),
        reversed=tuple(entry[2] == "true" for entry in entries),
        fixed_link=indices[0],
        end_effector_link=indices[1],
        active=tuple(loop.attrib["active"].split()),
        cut=loop.attrib["cut"],
        frame1=frames[0],
        frame2=frames[1],
        weld_type=weld.get("type", ""),
        link_radius=_positive(loop, "link_radius", where),
        joint_radius=_positive(loop, "joint_radius", where),
        mass=_mass_model(loop, len(entries), where),
    )


def _mass_model(loop: ET.Element, n: int, where: str) -> MassModel:
    """The mass attributes of a ``<lkm:loop>`` element."""
    missing = [a for a in ("length_unit", "joint_masses", "payload") if loop.get(a) is None]
    if len(missing) == 3:
        raise URDFError(
            f"{where} has no mass model (length_unit, joint_masses, payload): the file predates "
            "lkm-pin's mass model (massless ghost, density per knot unit^3); write it again "
            "with this version (lkm urdf, or KnotManipulator.save_urdf)"
        )
    masses = _read(loop, "joint_masses", n, where, hint=f"one mass >= 0 [kg] per joint, {n} joints")
    payload = _read(loop, "payload", 1, where, hint="a mass >= 0 [kg]")
    for attribute, values in (("joint_masses", masses), ("payload", payload)):
        if (values < 0.0).any():
            raise URDFError(
                f"{where} has {attribute}={loop.get(attribute)!r}; expected masses >= 0 [kg]"
            )
    point = loop.get("payload_point")
    return MassModel(
        length_unit=_positive(loop, "length_unit", where),
        density=_positive(loop, "density", where),
        joint_masses=tuple(float(m) for m in masses),
        payload=float(payload[0]),
        payload_point=None
        if point is None
        else tuple(float(x) for x in _read(loop, "payload_point", 3, where)),  # type: ignore[arg-type]
    )


def loop_layout(spec: LoopSpec) -> TreeLayout:
    """The tree layout that a ``<lkm:loop>`` element describes.

    Raises:
        URDFError: If its cut is not one of its labels or a link index is out of range.
    """
    n = len(spec.labels)
    if spec.cut not in spec.labels:
        raise URDFError(
            f"the <lkm:loop> cut joint {spec.cut!r} is not one of its labels {spec.labels}"
        )
    for attribute, value in (
        ("fixed_link", spec.fixed_link),
        ("end_effector_link", spec.end_effector_link),
    ):
        if not 0 <= value < n:
            raise URDFError(
                f"the <lkm:loop> element has {attribute}={value}; expected a link index 0..{n - 1}"
            )
    if spec.end_effector_link == spec.fixed_link:
        raise URDFError(
            f"the <lkm:loop> end-effector link {spec.end_effector_link} is the fixed link"
        )
    return TreeLayout(n, spec.fixed_link, spec.labels.index(spec.cut))


# ---------------------------------------------------------------------- links and joints


@dataclass(frozen=True)
class ShapeSpec:
    """One ``<visual>`` or ``<collision>`` element of a link, as the file has it.

    Attributes:
        name: Its name attribute ("" if none).
        kind: "cylinder" or "sphere".
        xyz: Its origin in the link frame [length].
        rpy: Its orientation in the link frame (roll, pitch, yaw) [rad].
        radius: [length].
        length: The cylinder's length (0 for a sphere) [length].
    """

    name: str
    kind: str
    xyz: NDArray[np.float64]
    rpy: NDArray[np.float64]
    radius: float
    length: float


@dataclass(frozen=True)
class InertialSpec:
    """A link's ``<inertial>`` element: mass, centre and inertia in the link frame."""

    xyz: NDArray[np.float64]
    rpy: NDArray[np.float64]
    mass: float
    inertia: NDArray[np.float64]


@dataclass(frozen=True)
class LinkSpec:
    """A ``<link>`` element: its inertial and its visual and collision shapes."""

    name: str
    inertial: InertialSpec | None
    visual: tuple[ShapeSpec, ...]
    collision: tuple[ShapeSpec, ...]


@dataclass(frozen=True)
class JointSpec:
    """A ``<joint>`` element: type, parent and child links and limits (if any) [rad]."""

    name: str
    type: str
    parent: str
    child: str
    limits: tuple[float, float] | None


@dataclass(frozen=True)
class TreeSpec:
    """The links and joints of a URDF, checked against its ``<lkm:loop>`` element.

    Attributes:
        layout: The tree layout the loop element describes.
        links: By name: link_0 .. link_{n-1} and the ghost of the closed link.
        joints: By name: the joints the loop element lists.
        text: The document as checked, serialised again: the text to give the URDF
            parsers, so that they read what was checked (attribute values as an
            XML parser normalises them, entities expanded, comments dropped).
    """

    layout: TreeLayout
    links: Mapping[str, LinkSpec]
    joints: Mapping[str, JointSpec]
    text: str


def _only(element: ET.Element, allowed: Sequence[str], where: str) -> None:
    for child in element:
        if child.tag not in allowed:
            listed = ", ".join(f"<{tag}>" for tag in allowed) or "nothing"
            raise URDFError(
                f"{where} has a <{_tag(child)}> element; an lkm-pin file has {listed} there"
            )


def _one(element: ET.Element, tag: str, where: str) -> ET.Element | None:
    found = element.findall(tag)
    if len(found) > 1:
        raise URDFError(f"{where} has {len(found)} <{tag}> elements; expected at most one")
    return found[0] if found else None


def _origin_of(element: ET.Element, where: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    origin = _one(element, "origin", where)
    if origin is None:
        return np.zeros(3), np.zeros(3)
    where = f"{where} <origin>"
    return (
        _read(origin, "xyz", 3, where, default=(0.0, 0.0, 0.0)),
        _read(origin, "rpy", 3, where, default=(0.0, 0.0, 0.0)),
    )


def _check_material(material: ET.Element, where: str) -> None:
    where = f"{where} <material {material.get('name', '')!r}>"
    _only(material, ("color",), where)
    color = material.find("color")
    if color is not None:
        rgba = _read(color, "rgba", 4, f"{where} <color>", hint="red, green, blue, alpha in [0, 1]")
        if not ((rgba >= 0.0) & (rgba <= 1.0)).all():
            raise URDFError(
                f"{where} <color> has rgba={color.get('rgba')!r}; expected 4 numbers in [0, 1]"
            )


def _shape(element: ET.Element, tag: str, link: str, spec: LoopSpec) -> ShapeSpec:
    name = element.get("name", "")
    label = f" {name!r}" if name else ""
    where = f"{link} {tag}{label}"
    _only(
        element,
        ("origin", "geometry", "material") if tag == "visual" else ("origin", "geometry"),
        where,
    )
    if tag == "visual":
        material = _one(element, "material", where)
        if material is not None:
            _check_material(material, where)
    xyz, rpy = _origin_of(element, where)
    geometry = element.findall("geometry")
    shapes = [shape for g in geometry for shape in g]
    expected = (
        f"a cylinder of radius {spec.link_radius:.10g} along the stick and spheres of radius "
        f"{spec.joint_radius:.10g} at its joints, as lkm-pin writes (no other shapes, no files)"
    )
    if len(geometry) != 1 or len(shapes) != 1:
        raise URDFError(
            f"{where} has {len(shapes)} shapes in {len(geometry)} <geometry> elements; expected "
            f"one shape: {expected}"
        )
    shape = shapes[0]
    if shape.tag == "cylinder":
        where = f"{link} {tag} cylinder{label}"
        hint = f"the <lkm:loop> link_radius {spec.link_radius:.10g}"
        radius = float(_read(shape, "radius", 1, where, hint=hint)[0])
        length = float(_read(shape, "length", 1, where, hint="the stick length")[0])
        return ShapeSpec(name, "cylinder", xyz, rpy, radius, length)
    if shape.tag == "sphere":
        where = f"{link} {tag} sphere{label}"
        hint = f"the <lkm:loop> joint_radius {spec.joint_radius:.10g}"
        radius = float(_read(shape, "radius", 1, where, hint=hint)[0])
        return ShapeSpec(name, "sphere", xyz, rpy, radius, 0.0)
    attributes = "".join(f" {key}={value!r}" for key, value in shape.attrib.items())
    raise URDFError(f"{where} is a <{_tag(shape)}{attributes}>; expected {expected}")


def _inertial(element: ET.Element, where: str) -> InertialSpec:
    where = f"{where} <inertial>"
    _only(element, ("origin", "mass", "inertia"), where)
    xyz, rpy = _origin_of(element, where)
    mass_element = _one(element, "mass", where)
    inertia_element = _one(element, "inertia", where)
    if mass_element is None or inertia_element is None:
        raise URDFError(f"{where} needs a <mass> and an <inertia>")
    mass = float(_read(mass_element, "value", 1, f"{where} <mass>")[0])
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    ixx, ixy, ixz, iyy, iyz, izz = (
        float(_read(inertia_element, key, 1, f"{where} <inertia>")[0]) for key in names
    )
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return InertialSpec(xyz, rpy, mass, inertia)


def _link(element: ET.Element, spec: LoopSpec) -> LinkSpec:
    name = element.attrib["name"]
    where = _link_words(name, spec.labels)
    _only(element, ("inertial", "visual", "collision"), where)
    inertial = _one(element, "inertial", where)
    return LinkSpec(
        name,
        None if inertial is None else _inertial(inertial, where),
        tuple(_shape(e, "visual", where, spec) for e in element.findall("visual")),
        tuple(_shape(e, "collision", where, spec) for e in element.findall("collision")),
    )


def _joint(element: ET.Element) -> JointSpec:
    name = element.attrib["name"]
    where = f"joint {name!r}"
    _only(element, ("parent", "child", "origin", "axis", "limit"), where)
    kind = element.get("type", "")
    if kind not in ("revolute", "continuous"):
        raise URDFError(f"{where} has type={kind!r}; expected 'revolute' or 'continuous'")
    links = []
    for tag in ("parent", "child"):
        found = _one(element, tag, where)
        if found is None or "link" not in found.attrib:
            raise URDFError(f"{where} needs a <{tag} link=...>")
        links.append(found.attrib["link"])
    _origin_of(element, where)
    axis = _one(element, "axis", where)
    if axis is not None:
        _read(axis, "xyz", 3, f"{where} <axis>", hint="the joint's home axis")
    limit = _one(element, "limit", where)
    limits = None
    if kind == "revolute":
        if limit is None:
            raise URDFError(
                f"{where} is revolute without a <limit>; a joint without limits is continuous"
            )
        lower, upper, effort, velocity = (
            float(_read(limit, key, 1, f"{where} <limit>")[0])
            for key in ("lower", "upper", "effort", "velocity")
        )
        if effort < 0.0 or velocity < 0.0:
            raise URDFError(
                f"{where} <limit> has effort={limit.get('effort')!r} velocity="
                f"{limit.get('velocity')!r}; expected numbers >= 0"
            )
        limits = (lower, upper)
    elif limit is not None:
        raise URDFError(f"{where} is continuous but has a <limit>; a joint with limits is revolute")
    return JointSpec(name, kind, links[0], links[1], limits)


def _link_words(name: str, labels: Sequence[str]) -> str:
    """Link 'link_3' (stick CD), or the name alone for other links."""
    match = re.fullmatch(r"link_(\d+)", name)
    if match and int(match.group(1)) < len(labels):
        k = int(match.group(1))
        return f"link {name!r} (stick {labels[k - 1]}{labels[k]})"
    return f"link {name!r}"


def _names(names: Sequence[str]) -> str:
    return ", ".join(repr(name) for name in names) or "none"


def read_tree(urdf_text: str, spec: LoopSpec) -> TreeSpec:
    """Read and check the links and joints of a URDF against its ``<lkm:loop>`` element.

    Only what :func:`build_urdf` writes passes, before any URDF parser sees the
    text: materials with colours, the links link_0 .. link_{n-1} and the ghost
    of the closed link, the joints the loop element lists with the parents and
    children of its tree layout, revolute joints with limits and continuous ones
    without. Each link holds an inertial and only cylinders and spheres (no
    meshes or other files); the ghost holds nothing. Every number is a finite
    decimal number (vectors separated by spaces). :func:`check_geometry` then
    compares the values with the knot; the URDF parsers are given
    :attr:`TreeSpec.text`, the document as checked.

    Raises:
        URDFError: Naming the link or joint and the offending value.
    """
    root = _root(urdf_text)
    layout = loop_layout(spec)
    n = layout.n
    if root.tag != "robot":
        raise URDFError(f"the document's root is <{_tag(root)}>; a URDF's root is <robot>")
    if root.get("version", "1.0") != "1.0":
        raise URDFError(f"the <robot> has version={root.get('version')!r}; expected '1.0' or none")
    links: dict[str, LinkSpec] = {}
    joints: dict[str, JointSpec] = {}
    for element in root:
        if element.tag == _LOOP:
            continue
        if element.tag == "material":
            _check_material(element, "the robot")
            continue
        if element.tag not in ("link", "joint"):
            raise URDFError(
                f"the URDF has a <{_tag(element)}> element; an lkm-pin file has only <material>, "
                "<link>, <joint> and <lkm:loop> elements"
            )
        kind = element.tag
        name = element.get("name")
        if name is None:
            raise URDFError(f"the URDF has a <{kind}> without a name")
        table: dict[str, LinkSpec] | dict[str, JointSpec] = links if kind == "link" else joints
        if name in table:
            raise URDFError(f"the URDF has two {kind}s named {name!r}")
        if kind == "link":
            links[name] = _link(element, spec)
        else:
            joints[name] = _joint(element)
    closed = layout.closed_link
    expected_links = [link_name(k) for k in range(n)] + [ghost_name(closed)]
    missing = [name for name in expected_links if name not in links]
    extra = [name for name in links if name not in expected_links]
    if missing or extra:
        raise URDFError(
            f"the URDF's links are not those of its {n}-joint <lkm:loop> cut at {spec.cut}: "
            f"missing {_names(missing)}; unexpected {_names(extra)} (expected link_0 .. "
            f"link_{n - 1} and {ghost_name(closed)!r})"
        )
    missing = [name for name in spec.joint_names if name not in joints]
    extra = [name for name in joints if name not in spec.joint_names]
    if missing or extra:
        raise URDFError(
            f"the URDF's joints are not those its <lkm:loop> lists: missing {_names(missing)}; "
            f"unexpected {_names(extra)}"
        )
    for j, name in enumerate(spec.joint_names):
        if j == layout.cut:
            parent, child = link_name(j), ghost_name(closed)
        elif layout.is_reversed(j):
            parent, child = link_name((j + 1) % n), link_name(j)
        else:
            parent, child = link_name(j), link_name((j + 1) % n)
        joint = joints[name]
        if (joint.parent, joint.child) != (parent, child):
            raise URDFError(
                f"joint {name!r} (joint {spec.labels[j]}) links {joint.parent!r} to "
                f"{joint.child!r}; expected {parent!r} to {child!r} (cut at {spec.cut}, "
                f"link {layout.fixed_link} fixed)"
            )
    ghost = links[ghost_name(closed)]
    held = [
        f"<{tag}>"
        for tag, present in (("visual", bool(ghost.visual)), ("collision", bool(ghost.collision)))
        if present
    ]
    if held:
        raise URDFError(
            f"link {ghost.name!r} has {', '.join(held)}; expected an <inertial> only: the ghost "
            f"of link {closed} has no geometry"
        )
    for name in (*(link_name(k) for k in range(n)), ghost.name):
        if links[name].inertial is None:
            raise URDFError(
                f"{_link_words(name, spec.labels)} has no <inertial>; expected "
                + (f"half of link {closed}'s" if name == ghost.name else "its stick's")
                + " (a mass model in every link)"
            )
    return TreeSpec(layout, links, joints, ET.tostring(root, encoding="unicode"))


def _vec_words(x: NDArray[np.float64]) -> str:
    return "(" + ", ".join(f"{v + 0.0:.10g}" for v in x) + ")"


def _named(kind: str, name: str) -> str:
    return f"{kind} {name!r}" if name else kind


def _close(value: float, expected: float) -> bool:
    return abs(value - expected) <= VALUE_TOLERANCE * abs(expected)


def check_geometry(
    tree: TreeSpec,
    spec: LoopSpec,
    knot: LatticeKnot,
    frames: Mapping[str, pin.SE3],
) -> None:
    """Check each link's shapes and inertial against what :func:`build_urdf` writes.

    Each link's visual and collision elements must be exactly one cylinder along
    its stick (centre at the stick's midpoint, radius the loop element's
    ``link_radius``, length the stick's) and a sphere of radius ``joint_radius``
    at each joint it carries (:func:`sphere_joints`); its inertial that of a
    link's share of :func:`~lkm_pin.model.mass.body_inertias` for the loop element's
    mass model (the ghost's too). Radii, lengths, masses and
    inertias agree within :data:`VALUE_TOLERANCE` (relative), positions within
    ``GEOMETRY_TOLERANCE`` times the longest stick, directions within
    ``GEOMETRY_TOLERANCE``.

    Args:
        tree: The file's links (:func:`read_tree`).
        spec: Its ``<lkm:loop>`` element.
        knot: The knot its joints describe.
        frames: Each link frame's placement at home, in the fixed frame at joint A.

    Raises:
        URDFError: Naming the link, the element and the value that differ, and
            the value expected (in the link frame, as the file writes it).
    """
    layout = tree.layout
    n = knot.n
    atol = GEOMETRY_TOLERANCE * knot.scale
    spheres = sphere_joints(layout)
    bodies = body_inertias(knot, layout, spec.end_effector_link, spec.link_radius, spec.mass)
    for k in range(n):
        name = link_name(k)
        link = tree.links[name]
        where = _link_words(name, knot.labels)
        frame = frames[name]
        inverse = frame.inverse()
        stick = knot.sticks[(k - 1) % n]
        length = float(np.linalg.norm(stick))
        midpoint = knot.vertices[(k - 1) % n] + 0.5 * stick
        direction = stick / length
        for tag, shapes in (("visual", link.visual), ("collision", link.collision)):
            cylinders = [s for s in shapes if s.kind == "cylinder"]
            balls = [s for s in shapes if s.kind == "sphere"]
            if len(cylinders) != 1:
                raise URDFError(
                    f"{where} has {len(cylinders)} {tag} cylinders; expected one, the stick "
                    f"(radius {spec.link_radius:.10g}, length {length:.10g})"
                )
            cylinder = cylinders[0]
            what = f"{where} {tag} {_named('cylinder', cylinder.name)}"
            if not _close(cylinder.radius, spec.link_radius):
                raise URDFError(
                    f"{what} has radius {cylinder.radius:.10g}; expected the <lkm:loop> "
                    f"link_radius {spec.link_radius:.10g} (relative tolerance {VALUE_TOLERANCE:g})"
                )
            if not _close(cylinder.length, length):
                raise URDFError(
                    f"{what} has length {cylinder.length:.10g}; expected the stick length "
                    f"{length:.10g} (relative tolerance {VALUE_TOLERANCE:g})"
                )
            placement = frame * pin.SE3(pin.rpy.rpyToMatrix(cylinder.rpy), cylinder.xyz)
            if np.linalg.norm(placement.translation - midpoint) > atol:
                raise URDFError(
                    f"{what} has origin xyz {_vec_words(cylinder.xyz)}; expected the stick's "
                    f"midpoint {_vec_words(inverse.act(midpoint))}"
                )
            axis = placement.rotation[:, 2]
            if np.linalg.norm(axis - (axis @ direction) * direction) > GEOMETRY_TOLERANCE:
                raise URDFError(
                    f"{what} has origin rpy {_vec_words(cylinder.rpy)}, which puts its axis along "
                    f"{_vec_words(frame.rotation.T @ axis)}; expected along "
                    f"the stick {_vec_words(frame.rotation.T @ direction)} (rpy "
                    f"{_vec_words(np.array(_CYLINDER_RPY[int(np.argmax(np.abs(stick)))]))})"
                )
            joints = spheres[k]
            if len(balls) != len(joints):
                raise URDFError(
                    f"{where} has {len(balls)} {tag} spheres; expected {len(joints)}, of radius "
                    f"{spec.joint_radius:.10g} at joint(s) "
                    + ", ".join(knot.labels[j] for j in joints)
                )
            centres = [(frame * pin.SE3(np.eye(3), ball.xyz)).translation for ball in balls]
            for j in joints:
                t = int(np.argmin([np.linalg.norm(c - knot.vertices[j]) for c in centres]))
                ball = balls[t]
                what = f"{where} {tag} {_named('sphere', ball.name)}"
                if np.linalg.norm(centres[t] - knot.vertices[j]) > atol:
                    raise URDFError(
                        f"{what} has origin xyz {_vec_words(ball.xyz)}; expected joint "
                        f"{knot.labels[j]} at {_vec_words(inverse.act(knot.vertices[j]))}"
                    )
                if not _close(ball.radius, spec.joint_radius):
                    raise URDFError(
                        f"{what} has radius {ball.radius:.10g}; expected the <lkm:loop> "
                        f"joint_radius {spec.joint_radius:.10g} (relative tolerance "
                        f"{VALUE_TOLERANCE:g})"
                    )
                centres[t] = np.full(3, np.inf)  # each sphere stands for one joint
        _check_inertial(
            link, where, spec, bodies[k], frame, _share(k, layout, "its stick"), knot.scale
        )
    ghost = ghost_name(layout.closed_link)
    _check_inertial(
        tree.links[ghost],
        _link_words(ghost, knot.labels),
        spec,
        bodies["ghost"],
        frames[ghost],
        f"half of link {layout.closed_link}'s",
        knot.scale,
    )


def _share(k: int, layout: TreeLayout, what: str) -> str:
    if k == layout.closed_link:
        return f"half of {what}, joint masses and payload (the ghost holds the other half)"
    return f"{what}, joint masses and payload"


def _check_inertial(
    link: LinkSpec,
    where: str,
    spec: LoopSpec,
    expected: pin.Inertia,
    frame: pin.SE3,
    what: str,
    scale: float,
) -> None:
    """A link's ``<inertial>`` against the fixed-frame inertia at home it should hold."""
    inertial = link.inertial
    assert inertial is not None  # read_tree requires one
    mass = spec.mass
    model = (
        f"{what} (stick radius {spec.link_radius:.10g}, density {mass.density:.10g} kg/m^3, "
        f"length_unit {mass.length_unit:.10g} m; relative tolerance {VALUE_TOLERANCE:g})"
    )
    where = f"{where} <inertial>"
    if not _close(inertial.mass, expected.mass):
        raise URDFError(
            f"{where} has mass {inertial.mass:.10g}; expected {expected.mass:.10g}, {model}"
        )
    placement = frame * pin.SE3(pin.rpy.rpyToMatrix(inertial.rpy), inertial.xyz)
    inverse = frame.inverse()
    if np.linalg.norm(placement.translation - expected.lever) > GEOMETRY_TOLERANCE * scale:
        raise URDFError(
            f"{where} has origin xyz {_vec_words(inertial.xyz)}; expected the centre of mass "
            f"{_vec_words(inverse.act(expected.lever))}, {model}"
        )
    # The file's inertia about its origin, axes of its rpy, turned to the fixed frame.
    given = placement.rotation @ inertial.inertia @ placement.rotation.T
    wanted = expected.inertia
    if np.abs(given - wanted).max() > VALUE_TOLERANCE * np.abs(wanted).max():
        local = frame.rotation.T @ wanted @ frame.rotation
        shown = " ".join(f"{key}={inertial.inertia[r, c]:.10g}" for key, r, c in _INERTIA_ENTRIES)
        asked = " ".join(f"{key}={local[r, c] + 0.0:.10g}" for key, r, c in _INERTIA_ENTRIES)
        raise URDFError(f"{where} has {shown}; expected {asked} (rpy 0 0 0), {model}")

"""URDF of a lattice knot manipulator: an open tree plus a closure element.

A closed chain has no URDF of its own, so the loop is cut at one joint.

* The **root** is the fixed link f; its frame is the fixed frame at joint A.
* **Branch 1** runs forward from the fixed link through joints f, f+1, ...,
  up to and including the cut joint k, whose child is a *ghost* of link k+1
  (a massless copy with no geometry).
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
and the inertia of a solid cylinder of the given density.

Joints without limits are URDF ``continuous`` joints; joints with limits are
``revolute`` joints whose ``<limit>`` holds the bounds [rad].
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import URDFError
from ..knots import LatticeKnot

#: XML namespace of the closure extension element.
NAMESPACE = "urn:lkm-pin:loop:1"
ET.register_namespace("lkm", NAMESPACE)

ACTIVE_RGBA = (0.85, 0.1, 0.1, 1.0)
PASSIVE_RGBA = (0.75, 0.75, 0.78, 1.0)
STICK_RGBA = (0.25, 0.45, 0.75, 1.0)

_HALF_PI = math.pi / 2.0
#: Roll-pitch-yaw taking a URDF cylinder's z axis onto the lattice axis x, y or z.
_CYLINDER_RPY = ((0.0, _HALF_PI, 0.0), (-_HALF_PI, 0.0, 0.0), (0.0, 0.0, 0.0))


def link_name(k: int) -> str:
    """URDF name of link k."""
    return f"link_{k}"


def ghost_name(k: int) -> str:
    """URDF name of the ghost copy of link k that ends branch 1."""
    return f"link_{k}_ghost"


def joint_name(label: str) -> str:
    """URDF name of the joint with this label."""
    return f"joint_{label}"


@dataclass(frozen=True)
class TreeLayout:
    """How the loop is cut into a tree.

    Attributes:
        n: Number of joints.
        fixed_link: The root link f.
        cut: Loop index of the cut joint k.
        forward: Joints of branch 1 in tree order (f, f+1, ..., k).
        backward: Joints of branch 2 in tree order (f-1, f-2, ..., k+1).
    """

    n: int
    fixed_link: int
    cut: int

    @property
    def forward(self) -> tuple[int, ...]:
        """Joints of branch 1 in tree order (f, f+1, ..., k)."""
        count = (self.cut - self.fixed_link) % self.n + 1
        return tuple((self.fixed_link + t) % self.n for t in range(count))

    @property
    def backward(self) -> tuple[int, ...]:
        """Joints of branch 2 in tree order (f-1, f-2, ..., k+1)."""
        count = self.n - len(self.forward)
        return tuple((self.fixed_link - 1 - t) % self.n for t in range(count))

    def is_reversed(self, joint: int) -> bool:
        """True for a joint of branch 2 (parent link i+1, child link i)."""
        return joint in self.backward

    @property
    def closed_link(self) -> int:
        """The link k+1 that the weld closes (ghost in branch 1, real in branch 2)."""
        return (self.cut + 1) % self.n

    def link_origins(self, vertices: NDArray[np.float64]) -> dict[int, NDArray[np.float64]]:
        """Each link's frame origin (its tree parent joint; the root at the origin) at home."""
        origins: dict[int, NDArray[np.float64]] = {self.fixed_link: np.zeros(3)}
        for j in self.forward[:-1]:
            origins[(j + 1) % self.n] = vertices[j]
        for j in self.backward:
            origins[j] = vertices[j]
        return origins

    def link_joint(self, k: int) -> int | None:
        """The loop joint whose tree child is link k (None for the root)."""
        if k == self.fixed_link:
            return None
        return (k - 1) % self.n if (k - 1) % self.n in self.forward[:-1] else k


def stick_inertia(
    knot: LatticeKnot, k: int, radius: float, density: float
) -> tuple[float, NDArray[np.float64], list[float]]:
    """Mass, centre (fixed frame, home) and principal moments of link k's solid cylinder.

    The moments are about the centre along x, y, z (the stick lies along one of them):
    m r^2 / 2 along the stick, m (3 r^2 + l^2) / 12 across it.
    """
    start, stick = knot.vertices[(k - 1) % knot.n], knot.sticks[(k - 1) % knot.n]
    length = float(np.linalg.norm(stick))
    mass = density * math.pi * radius**2 * length
    across = mass * (3.0 * radius**2 + length**2) / 12.0
    moments = [across, across, across]
    moments[int(np.argmax(np.abs(stick)))] = 0.5 * mass * radius**2
    return mass, start + 0.5 * stick, moments


def default_cut(n: int, fixed_link: int) -> int:
    """The cut that splits the loop into two branches of n/2 joints (halving tree depth).

    For the trefoil with link 0 fixed this is joint F (index 5).
    """
    return (fixed_link + n // 2 - 1) % n


def _fmt(x: float) -> str:
    return repr(float(x) + 0.0)


def _vec(x: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(_fmt(v) for v in x)


def _origin(parent: ET.Element, xyz: NDArray[np.float64], rpy: Sequence[float] = (0, 0, 0)) -> None:
    ET.SubElement(parent, "origin", xyz=_vec(xyz), rpy=_vec(rpy))


def _material(parent: ET.Element, name: str, rgba: Sequence[float]) -> None:
    material = ET.SubElement(parent, "material", name=name)
    ET.SubElement(material, "color", rgba=_vec(rgba))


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
    density: float,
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
        density: Mass per unit volume of the sticks [mass/length^3].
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
    # Joint spheres: on the tree child of each joint; the cut joint's on the real link k+1.
    sphere_owner = {(j + 1) % n: j for j in layout.forward[:-1]}
    sphere_owner.update({j: j for j in layout.backward})
    sphere_extra = {layout.closed_link: cut}

    def add_link(k: int) -> None:
        link = ET.SubElement(robot, "link", name=link_name(k))
        stick = sticks[(k - 1) % n]
        length = float(np.linalg.norm(stick))
        axis = int(np.argmax(np.abs(stick)))
        mass, centre, moments = stick_inertia(knot, k, link_radius, density)
        centre = centre - origins[k]
        inertial = ET.SubElement(link, "inertial")
        _origin(inertial, centre)
        ET.SubElement(inertial, "mass", value=_fmt(mass))
        ET.SubElement(
            inertial,
            "inertia",
            ixx=_fmt(moments[0]),
            ixy="0.0",
            ixz="0.0",
            iyy=_fmt(moments[1]),
            iyz="0.0",
            izz=_fmt(moments[2]),
        )
        for tag in ("visual", "collision"):
            element = ET.SubElement(link, tag, name=f"stick_{knot.link_name(k)}")
            _origin(element, centre, _CYLINDER_RPY[axis])
            geometry = ET.SubElement(element, "geometry")
            ET.SubElement(geometry, "cylinder", radius=_fmt(link_radius), length=_fmt(length))
            if tag == "visual":
                ET.SubElement(element, "material", name="stick")
        for joint in (sphere_owner.get(k), sphere_extra.get(k)):
            if joint is None:
                continue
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
            ET.SubElement(robot, "link", name=ghost_name(child))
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
        density=_fmt(density),
    )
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
        density: Stick density [mass/length^3].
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
    density: float


def _floats(text: str | None, count: int, what: str) -> NDArray[np.float64]:
    try:
        values = np.array([float(x) for x in (text or "").split()], dtype=float)
    except ValueError:
        raise URDFError(f"{what}: expected {count} numbers, got {text!r}") from None
    if values.shape != (count,):
        raise URDFError(f"{what}: expected {count} numbers, got {text!r}")
    return values


def read_loop(urdf_text: str) -> LoopSpec:
    """Read the closure element of a URDF written by :func:`build_urdf`.

    Raises:
        URDFError: If the text is not XML or has no well-formed ``<lkm:loop>``.
    """
    try:
        root = ET.fromstring(urdf_text.encode())
    except ET.ParseError as exc:
        raise URDFError(f"not a valid XML document: {exc}") from None
    loops = root.findall(f"{{{NAMESPACE}}}loop")
    if len(loops) > 1:
        raise URDFError(f"the URDF has {len(loops)} <lkm:loop> elements; one is expected")
    loop = loops[0] if loops else None
    if loop is None:
        raise URDFError(
            f'the URDF has no <lkm:loop xmlns:lkm="{NAMESPACE}"> element: it describes an '
            "open tree only, not a closed lattice knot manipulator"
        )
    try:
        joints = loop.findall(f"{{{NAMESPACE}}}joint")
        weld = loop.find(f"{{{NAMESPACE}}}weld")
        if weld is None or not joints:
            raise URDFError("the <lkm:loop> element needs <lkm:joint> entries and an <lkm:weld>")
        frames = []
        for tag in ("frame1", "frame2"):
            frame = weld.find(f"{{{NAMESPACE}}}{tag}")
            if frame is None or "link" not in frame.attrib:
                raise URDFError(f"the <lkm:weld> element needs an <lkm:{tag} link=...>")
            frames.append(
                WeldFrame(
                    frame.attrib["link"],
                    _floats(frame.get("xyz"), 3, f"lkm:{tag} xyz"),
                    _floats(frame.get("rpy"), 3, f"lkm:{tag} rpy"),
                )
            )
        return LoopSpec(
            knot_name=loop.get("knot", ""),
            labels=tuple(j.attrib["label"] for j in joints),
            joint_names=tuple(j.attrib["name"] for j in joints),
            reversed=tuple(j.attrib["reversed"] == "true" for j in joints),
            fixed_link=int(loop.attrib["fixed_link"]),
            end_effector_link=int(loop.attrib["end_effector_link"]),
            active=tuple(loop.attrib["active"].split()),
            cut=loop.attrib["cut"],
            frame1=frames[0],
            frame2=frames[1],
            weld_type=weld.get("type", ""),
            link_radius=float(loop.attrib["link_radius"]),
            joint_radius=float(loop.attrib["joint_radius"]),
            density=float(loop.attrib["density"]),
        )
    except KeyError as exc:
        raise URDFError(f"the <lkm:loop> element lacks the attribute {exc.args[0]!r}") from None
    except ValueError as exc:
        if isinstance(exc, URDFError):
            raise
        raise URDFError(f"the <lkm:loop> element has a malformed value: {exc}") from None

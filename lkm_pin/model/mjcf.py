"""MJCF of a knot manipulator: the closed loop for MuJoCo (and Pinocchio's MJCF parser).

MJCF carries loops natively, so the file is the package's Pinocchio tree plus
one weld. :func:`build_mjcf` reads everything from the loop model itself
(``loop.model``: parents, joint placements, joint axes, inertias and BODY
frames for names; ``loop.geometry`` for the stick capsules; ``loop.weld`` for
the closure), and re-derives nothing from the knot.

What maps to what:

* Pinocchio's universe (the fixed link, ``link_0`` for the trefoil) is one
  body under ``<worldbody>`` without a joint, holding both branches: Pinocchio
  4.1's MJCF parser keeps only the first body tree under ``<worldbody>``.
  Its ``<inertial>`` is the universe's inertia (which
  ``pin.computeTotalMass`` does not count: it sums the moving bodies only).
* Each Pinocchio joint j is one ``<body>``, named after the BODY frame on
  that joint (``link_k``, the ghost ``link_k_ghost``), nested as
  ``model.parents`` says, at ``jointPlacements[j]`` (``pos`` and, when not the
  identity, ``quat`` w x y z) with one ``hinge`` joint at its origin named as
  in the URDF (``joint_A``...), its axis the angular part of the joint's motion
  subspace. A joint with finite limits (``loop.limits``) gets ``range`` and
  ``limited="true"``; a continuous joint is an unlimited hinge (its MuJoCo
  ``qpos`` is the angle, Pinocchio's (cos, sin) pair's argument).
* Each body has an explicit ``<inertial>`` (``inertiafromgeom="false"``):
  ``pos`` the inertia's lever, ``fullinertia`` its rotational inertia about
  the centre of mass in the body frame, ``mass`` its mass.
* Each stick capsule of ``loop.geometry`` is a ``capsule`` geom
  (``fromto`` its two axis ends, ``size`` its radius) of the body of its
  joint, the one colliding geom class (``group`` 0); each joint has a sphere
  of ``loop.joint_radius`` at its body's origin (the cut joint's on the real
  closed link, at ``weld.joint2_placement``), visual only (``group`` 1, ``contype`` and
  ``conaffinity`` 0, red if active). The ghost has no geoms.
* The closure is ``<equality><weld>`` between ``body1`` the ghost (the body of
  ``weld.joint1_id``) and ``body2`` the real closed link (``weld.joint2_id``),
  with ``anchor`` 0 (the weld point is body2's origin) and ``relpose`` the
  pose of body2 in body1 when the weld's two frames coincide,
  ``joint1_placement * joint2_placement.inverse()`` (pos, quat w x y z). The
  anchor is 0 because MuJoCo and Pinocchio read a non-zero one differently
  (measured, MuJoCo 4.1 and Pinocchio 4.1): MuJoCo's engine welds the point
  ``relpose.pos`` of body1 to the point ``anchor`` of body2, Pinocchio's parser
  the point ``relpose * anchor`` of body1, as MuJoCo's documentation says. With
  anchor 0 both weld body2's origin to the point ``relpose.pos`` of body1, and
  the constraint is the package's weld (same frames up to a fixed offset on
  the real link, so the same closed set and the same twist Jacobian).
* ``<contact><exclude>`` for every pair of loop-adjacent links (k, k + 1 mod
  n) and for the ghost with its tree parent, its tree children and the link
  it copies: their capsules overlap at every joint by construction.
* One ``<motor>`` per active joint, ``gear`` 1, unlimited ``ctrl``: the
  joint torque [N m]. Passive joints have no actuator and no damping.

Units: SI. The Pinocchio model is in knot units; the bodies, inertials and
weld come from its SI copy (:func:`~lkm_pin.model.units.scale_model`, by
``loop.length_unit`` u, metres per knot unit, 1e-3 when the loop model has
none), and the geoms' radii and positions are multiplied by u; masses [kg]
and angles [rad] are unchanged.

Solver choices (measured on the trefoil with MuJoCo 4.1: free fall from rest
at the closed configuration with actives 0.2 rad, 1 s, contacts off):

* The weld's ``solref`` is (2 dt, 1): a critically damped constraint with the
  smallest time constant MuJoCo accepts without turning off its ``refsafe``
  safety (it clamps any smaller one to 2 dt). The largest weld error
  |angle| + |offset| / L (L the longest stick) over the fall with RK4 was
  3.5e-5 at dt 1e-3 and 9.1e-6 at dt 5e-4; at dt 1e-3 a time constant of
  dt (``refsafe`` off) gave 9.9e-5 and one of 4 dt 9.7e-5, both worse.
* ``solimp`` (0.9999, 0.9999, 1e-3, 0.5, 2): the impedance d = 0.9999 at any
  violation, MuJoCo's largest (it clamps dmin and dmax to 0.9999), so the
  regularisation (1 - d) / d is 1e-4 of the weld's effective inverse mass.
  MuJoCo's default (0.9, 0.95, ...) gave 2e-2, (0.99, 0.99, ...) 2.4e-3.
* ``<option>``: the Newton solver with ``tolerance`` 1e-12 and ``iterations``
  100 (one 6-row weld: Newton converges in a few iterations, and the forces
  are then exact to that level rather than to the default 1e-8), the
  ``dense`` Jacobian (12 dofs, nothing to gain from sparsity, and ``efc_J`` is
  a plain matrix). RK4 is the default integrator: Euler and implicitfast
  gave a weld error of 6.8e-3 at dt 1e-3 and joint angles 3e-3 rad off an
  RK4 reference at 0.1 s, RK4 3e-7 rad.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import InputError
from ..inputs import JointSpec, check_positive, parse_active
from .loop import LoopModel
from .mass import STANDARD_GRAVITY, check_gravity
from .units import scale_model, scale_placement

#: MuJoCo's integrators (``<option integrator>``).
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")

#: Metres per knot unit when the loop model carries no ``length_unit``.
DEFAULT_LENGTH_UNIT = 1e-3

#: The weld's impedance (dmin, dmax, width, midpoint, power): d = 0.9999 (MuJoCo's
#: largest) throughout.
WELD_SOLIMP = (0.9999, 0.9999, 1e-3, 0.5, 2.0)

#: The weld's damping ratio; its time constant is 2 timesteps (MuJoCo's smallest).
WELD_DAMPING_RATIO = 1.0

#: Newton solver tolerance and iteration cap (``<option tolerance iterations>``).
SOLVER_TOLERANCE = 1e-12
SOLVER_ITERATIONS = 100

STICK_RGBA = (0.25, 0.45, 0.75, 1.0)
ACTIVE_RGBA = (0.85, 0.1, 0.1, 1.0)
PASSIVE_RGBA = (0.75, 0.75, 0.78, 1.0)

#: A rotation this close to the identity (max abs entry of R - I) is written without quat.
_IDENTITY_TOLERANCE = 1e-15


def _fmt(x: float) -> str:
    return repr(float(x) + 0.0)


def _vec(x: Sequence[float] | NDArray[np.float64]) -> str:
    return " ".join(_fmt(v) for v in x)


def _quat(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = pin.Quaternion(np.asarray(rotation))
    q.normalize()
    return np.array([q.w, q.x, q.y, q.z])


def _set_pose(element: ET.Element, placement: pin.SE3) -> None:
    element.set("pos", _vec(placement.translation))
    if np.abs(placement.rotation - np.eye(3)).max() > _IDENTITY_TOLERANCE:
        element.set("quat", _vec(_quat(placement.rotation)))


def _axis(model: pin.Model, j: int) -> NDArray[np.float64]:
    """The unit axis of revolute joint j in its own frame (the motion subspace's angular part)."""
    joint = model.joints[j]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise InputError(
            f"loop.model joint {model.names[j]!r}", joint.shortname(), "a revolute joint"
        )
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    subspace = np.asarray(data.S).reshape(6)
    axis = subspace[3:]
    if np.abs(subspace[:3]).max() > 1e-12 or not abs(np.linalg.norm(axis) - 1.0) <= 1e-12:
        raise InputError(
            f"loop.model joint {model.names[j]!r}",
            subspace.round(12).tolist(),
            "a revolute joint about a unit axis through its frame's origin",
        )
    return axis


def _body_names(model: pin.Model) -> list[str]:
    """Each joint's body name: the BODY frame on it (identity placement), joint order."""
    names: list[str | None] = [None] * model.njoints
    for frame in model.frames:
        if frame.type != pin.FrameType.BODY:
            continue
        j = frame.parentJoint
        if names[j] is None and frame.placement.isIdentity(1e-12):
            names[j] = frame.name
    missing = [model.names[j] for j in range(model.njoints) if names[j] is None]
    if missing:
        raise InputError(
            "loop.model", missing, "a BODY frame at the origin of every joint (and the universe)"
        )
    return [str(name) for name in names]


def _check_inertia(name: str, inertia: pin.Inertia) -> None:
    moments = np.linalg.eigvalsh(np.asarray(inertia.inertia))
    if not (inertia.mass > 0.0 and moments.min() > 0.0 and np.isfinite(moments).all()):
        raise InputError(
            f"loop.model inertia of {name}",
            (float(inertia.mass), moments.tolist()),
            "positive mass and principal moments (MuJoCo moves no body without them; the "
            "ghost carries half the closed link's inertia in the loop model's mass model)",
        )


def build_mjcf(
    loop: LoopModel,
    active: str | Sequence[JointSpec],
    *,
    timestep: float = 1e-3,
    gravity: Sequence[float] | NDArray[np.float64] = (0.0, 0.0, -STANDARD_GRAVITY),
    integrator: str = "RK4",
) -> str:
    """MJCF text of the closed loop in SI units, with a motor on each active joint.

    See the module docstring for the mapping, the units and the solver settings.

    Args:
        loop: The loop model.
        active: The active joints (labels or loop indices, as
            :func:`lkm_pin.inputs.parse_active` reads them).
        timestep: Simulation time step [s], positive and finite.
        gravity: Gravity (x, y, z) in the fixed frame [m/s^2].
        integrator: One of MuJoCo's integrators, :data:`INTEGRATORS`.

    Raises:
        InputError: For a bad timestep, gravity or integrator, or a loop model
            with a body MuJoCo cannot move (zero mass or inertia).
        ActiveSetError: For an active set that is not n - 6 distinct joints.
    """
    check_positive("timestep", timestep)
    dt = float(timestep)
    g = check_gravity(gravity)
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise InputError("integrator", integrator, f"one of {', '.join(INTEGRATORS)}")
    active_set = set(parse_active(loop.labels, active))
    unit = getattr(loop, "length_unit", DEFAULT_LENGTH_UNIT)
    check_positive("loop.length_unit", unit)
    u = float(unit)

    names = _body_names(loop.model)
    for j in range(1, loop.model.njoints):
        _check_inertia(names[j], loop.model.inertias[j])
    model = scale_model(loop.model, u)  # SI: placements [m], inertias [kg m^2]
    loop_index = {jid: i for i, jid in enumerate(loop.joint_ids)}
    weld = loop.weld
    ghost, closed = weld.joint1_id, weld.joint2_id

    root = ET.Element("mujoco", model=str(loop.knot.name or "lattice_knot"))
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="false")
    ET.SubElement(
        root,
        "option",
        timestep=_fmt(dt),
        gravity=_vec(g),
        integrator=integrator,
        solver="Newton",
        jacobian="dense",
        tolerance=_fmt(SOLVER_TOLERANCE),
        iterations=str(SOLVER_ITERATIONS),
    )
    world = ET.SubElement(root, "worldbody")

    def add_inertial(body: ET.Element, inertia: pin.Inertia) -> None:
        if inertia.mass == 0.0:
            return
        moments = np.asarray(inertia.inertia)
        full = (
            moments[0, 0],
            moments[1, 1],
            moments[2, 2],
            moments[0, 1],
            moments[0, 2],
            moments[1, 2],
        )
        ET.SubElement(
            body,
            "inertial",
            pos=_vec(inertia.lever),
            mass=_fmt(inertia.mass),
            fullinertia=_vec(full),
        )

    def add_sphere(body: ET.Element, joint: int, position: NDArray[np.float64]) -> None:
        label = loop.labels[joint]
        ET.SubElement(
            body,
            "geom",
            name=f"joint_{label}_sphere",
            type="sphere",
            size=_fmt(loop.joint_radius * u),
            pos=_vec(position * u),
            group="1",
            contype="0",
            conaffinity="0",
            rgba=_vec(ACTIVE_RGBA if joint in active_set else PASSIVE_RGBA),
        )

    bodies: dict[int, ET.Element] = {}
    link0 = ET.SubElement(world, "body", name=names[0])
    add_inertial(link0, model.inertias[0])
    bodies[0] = link0
    for j in range(1, model.njoints):  # parents precede children in Pinocchio's order
        body = ET.SubElement(bodies[model.parents[j]], "body", name=names[j])
        _set_pose(body, model.jointPlacements[j])
        add_inertial(body, model.inertias[j])
        hinge = ET.SubElement(
            body, "joint", name=str(model.names[j]), type="hinge", axis=_vec(_axis(model, j))
        )
        i = loop_index[j]
        lower, upper = (float(x) for x in loop.limits[i])
        if math.isfinite(lower) and math.isfinite(upper):
            hinge.set("limited", "true")
            hinge.set("range", _vec((lower, upper)))
        else:
            hinge.set("limited", "false")
        if j != ghost:
            add_sphere(body, i, np.zeros(3))
        bodies[j] = body
    for obj in loop.geometry.geometryObjects:
        half = np.array([0.0, 0.0, obj.geometry.halfLength])
        ends = (obj.placement.act(-half) * u, obj.placement.act(half) * u)
        ET.SubElement(
            bodies[obj.parentJoint],
            "geom",
            name=obj.name,
            type="capsule",
            size=_fmt(obj.geometry.radius * u),
            fromto=_vec(np.concatenate(ends)),
            group="0",
            rgba=_vec(STICK_RGBA),
        )
    add_sphere(bodies[closed], loop_index[ghost], weld.joint2_placement.translation)

    equality = ET.SubElement(root, "equality")
    frame1, frame2 = (
        scale_placement(weld.joint1_placement, u),
        scale_placement(weld.joint2_placement, u),
    )
    relpose = frame1 * frame2.inverse()  # body2 in body1
    ET.SubElement(
        equality,
        "weld",
        name="loop_closure",
        body1=names[ghost],
        body2=names[closed],
        anchor="0.0 0.0 0.0",
        relpose=_vec(np.concatenate((relpose.translation, _quat(relpose.rotation)))),
        torquescale="1",
        solref=_vec((2.0 * dt, WELD_DAMPING_RATIO)),
        solimp=_vec(WELD_SOLIMP),
    )

    contact = ET.SubElement(root, "contact")
    link_body = {
        link: names[obj.parentJoint]
        for obj, link in zip(loop.geometry.geometryObjects, loop.capsule_links, strict=True)
    }
    n = loop.n
    pairs = [(link_body[k], link_body[(k + 1) % n]) for k in range(n)]
    ghost_neighbours = [model.parents[ghost], closed]
    ghost_neighbours += [j for j in range(1, model.njoints) if model.parents[j] == ghost]
    pairs += [(names[ghost], names[j]) for j in ghost_neighbours]
    seen = set()
    for a, b in pairs:
        if frozenset((a, b)) not in seen:
            seen.add(frozenset((a, b)))
            ET.SubElement(contact, "exclude", body1=a, body2=b)

    actuator = ET.SubElement(root, "actuator")
    for i in sorted(active_set):
        ET.SubElement(
            actuator,
            "motor",
            name=f"motor_{loop.labels[i]}",
            joint=str(model.names[loop.joint_ids[i]]),
            gear="1",
            ctrllimited="false",
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode") + "\n"

"""Independent reference computations shared by the tests.

Everything here is derived without the package's kinematics: the paper's
screws are transcribed from Eq. 4 and Eq. 5 as functions of a, b, c, and the
product-of-exponentials chain is built from the lattice vertices with
``pin.exp6`` only, so that tests compare two separate derivations.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import lkm_pin

#: (a, b, c) triples with a + c = 2 b (the closing family), c on both sides of b.
CLOSING_DIMENSIONS = [
    (150.0, 100.0, 50.0),
    (3.0, 2.0, 1.0),
    (1.2, 1.0, 0.8),
    (0.5, 1.0, 1.5),
    (7.0, 5.0, 3.0),
]

#: Tolerance of comparisons between two exact derivations (relative to the knot size).
EXACT = 1e-9


def paper_axes() -> np.ndarray:
    """Eq. 4: joint directions A..L, rows."""
    return np.array([(0, 0, 1), (1, 0, 0), (0, 1, 0)] * 4, dtype=float)


def paper_moments(a: float, b: float, c: float) -> np.ndarray:
    """Eq. 5: line moments of the joint axes about O, A..L, rows (as printed)."""
    return np.array(
        [
            (0, 0, 0),
            (0, 0, -c),
            (b, 0, 0),
            (c, -a, 0),
            (0, -b, b - c),
            (b - c, 0, a),
            (-(a - b), -(a - b), 0),
            (0, -(b - c), -b),
            (a, 0, b - c),
            (b, -b, 0),
            (0, -a, 0),
            (0, 0, b),
        ],
        dtype=float,
    )


def paper_jacobian(a: float, b: float, c: float) -> np.ndarray:
    """Eq. 7: the 6 x 12 loop Jacobian, columns (s; s_O) from Eq. 4 and 5."""
    return np.vstack([paper_axes().T, paper_moments(a, b, c).T])


def adjoint(M: pin.SE3, screw: np.ndarray) -> np.ndarray:
    """Transform a screw (w; v) by a rigid motion M (written out, not Pinocchio's action)."""
    w = M.rotation @ screw[:3]
    v = M.rotation @ screw[3:] + np.cross(M.translation, w)
    return np.concatenate([w, v])


def exp_screw(screw: np.ndarray, angle: float) -> pin.SE3:
    """Exp of a unit screw (w; v) times angle, through pin.exp6 (which takes (v; w))."""
    return pin.exp6(pin.Motion(screw[3:] * angle, screw[:3] * angle))


def tree_order(n: int, cut: int) -> tuple[list[int], list[int]]:
    """Forward joints 0..cut and backward joints n-1..cut+1 for link 0 fixed."""
    return list(range(cut + 1)), list(range(n - 1, cut, -1))


def poe_reference(knot: lkm_pin.LatticeKnot, q: np.ndarray, cut: int):
    """Closure error and loop Jacobian of the cut tree by products of exponentials.

    Returns (error (w; v) = log6 of ghost^-1 * real at the cut joint, 6 x n Jacobian
    whose column i is joint i's current screw, signed as in the paper's loop sum).
    """
    n = knot.n
    home = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T]).T
    forward, backward = tree_order(n, cut)
    columns = np.zeros((6, n))
    T = pin.SE3.Identity()
    for i in forward:
        columns[:, i] = adjoint(T, home[i])
        T = T * exp_screw(home[i], q[i])
    ghost = T
    T = pin.SE3.Identity()
    for j in backward:
        columns[:, j] = adjoint(T, home[j])
        T = T * exp_screw(home[j], -q[j])
    real = T
    M = pin.SE3(np.eye(3), knot.vertices[cut])
    c1Mc2 = M.inverse() * ghost.inverse() * real * M
    err = pin.log6(c1Mc2).vector
    return np.concatenate([err[3:], err[:3]]), columns


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> float:
    """Distance between segments p1q1 and p2q2 (Ericson, Real-Time Collision Detection 5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c, b = d1 @ r, d1 @ d2
    denom = a * e - b * b
    s = np.clip((b * f - c * e) / denom, 0.0, 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return float(np.linalg.norm(p1 + s * d1 - (p2 + t * d2)))


def joint_positions(knot: lkm_pin.LatticeKnot, q: np.ndarray, fixed: int, cut: int) -> np.ndarray:
    """(n, 3) joint positions of the tree cut at joint cut with link fixed fixed, by PoE.

    Branch 1 runs forward through joints fixed, ..., cut; branch 2 backward through
    fixed - 1, ..., cut + 1 (angles negated). Each joint sits on its tree parent, so
    its position is its vertex moved by the joints before it on its branch.
    """
    n = knot.n
    home = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T]).T
    forward = [(fixed + t) % n for t in range((cut - fixed) % n + 1)]
    backward = [(fixed - 1 - t) % n for t in range(n - len(forward))]
    positions = np.zeros((n, 3))
    for branch, sign in ((forward, 1.0), (backward, -1.0)):
        T = pin.SE3.Identity()
        for i in branch:
            positions[i] = T.act(knot.vertices[i])
            T = T * exp_screw(home[i], sign * q[i])
    return positions


def link_motion(knot: lkm_pin.LatticeKnot, q: np.ndarray, fixed: int, link: int) -> pin.SE3:
    """Rigid motion of a link from home at a closed q: exps of joints fixed, ..., link - 1."""
    n = knot.n
    home = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T]).T
    T = pin.SE3.Identity()
    for t in range((link - fixed) % n):
        i = (fixed + t) % n
        T = T * exp_screw(home[i], q[i])
    return T


def stick_distances(robot, q: np.ndarray) -> dict[tuple[int, int], float]:
    """Axis distances of all non-adjacent link pairs at q, from the PoE joint positions."""
    n = robot.n
    positions = joint_positions(robot.knot, q, robot.fixed_link, robot.labels.index(robot.cut))
    ends = {k: (positions[(k - 1) % n], positions[k]) for k in range(n)}
    out = {}
    for i in range(n):
        for j in range(i + 1, n):
            if (i - j) % n in (1, n - 1):
                continue
            out[(i, j)] = segment_distance(*ends[i], *ends[j])
    return out


def stick_inertias(
    knot: lkm_pin.LatticeKnot, radius: float, density: float, length_unit: float = 1e-3
) -> list[pin.Inertia]:
    """Each link's solid cylinder as a fixed-frame inertia at home (link k: vertex k-1 to k).

    Mass rho pi (r u)^2 (l u) [kg] (density in kg/m^3, u metres per knot unit) at
    the stick's midpoint; about it m r^2 / 2 along the stick and m (3 r^2 + l^2) / 12
    across it [kg * unit^2].
    """
    out = []
    for k in range(knot.n):
        start, end = knot.vertices[(k - 1) % knot.n], knot.vertices[k]
        length = float(np.linalg.norm(end - start))
        u = (end - start) / length
        mass = density * np.pi * (radius * length_unit) ** 2 * (length * length_unit)
        along = np.outer(u, u)
        rotational = 0.5 * mass * radius**2 * along + mass * (3 * radius**2 + length**2) / 12 * (
            np.eye(3) - along
        )
        out.append(pin.Inertia(mass, 0.5 * (start + end), rotational))
    return out


def world_inertias(model: pin.Model) -> list[pin.Inertia]:
    """The inertia of each joint's body in the fixed frame at the neutral configuration."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    return [data.oMi[j].act(model.inertias[j]) for j in range(model.njoints)]


def expected_world_inertias(
    model: pin.Model,
    knot: lkm_pin.LatticeKnot,
    radius: float,
    density: float,
    length_unit: float = 1e-3,
) -> list[pin.Inertia]:
    """:func:`stick_inertias` summed per Pinocchio joint, by the parent joint of frame link_k.

    The link with a ghost (frame link_k_ghost) gives half its inertia to the
    ghost's joint and half to its own.
    """
    sticks = stick_inertias(knot, radius, density, length_unit)
    out = [pin.Inertia.Zero() for _ in range(model.njoints)]
    for k in range(knot.n):
        joint = model.frames[model.getFrameId(f"link_{k}")].parentJoint
        stick = sticks[k]
        if model.existFrame(f"link_{k}_ghost"):
            half = pin.Inertia(0.5 * stick.mass, stick.lever, 0.5 * stick.inertia)
            ghost = model.frames[model.getFrameId(f"link_{k}_ghost")].parentJoint
            out[ghost] = out[ghost] + half
            stick = half
        out[joint] = out[joint] + stick
    return out

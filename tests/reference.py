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


def stick_distances(robot, q: np.ndarray) -> dict[tuple[int, int], float]:
    """Axis distances of all non-adjacent link pairs at q, from the joint positions."""
    positions = robot.joint_positions(q)
    n = robot.n
    ends = {k: (positions[(k - 1) % n], positions[k]) for k in range(n)}
    out = {}
    for i in range(n):
        for j in range(i + 1, n):
            if (i - j) % n in (1, n - 1):
                continue
            out[(i, j)] = segment_distance(*ends[i], *ends[j])
    return out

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

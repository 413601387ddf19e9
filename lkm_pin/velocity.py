"""First-order (velocity) analysis of a knot manipulator, the paper's Section 3.

The loop closure in screw coordinates (Eq. 3, 6) reads

.. math::

    J \\dot\\theta = \\sum_{i=0}^{n-1} \\dot\\theta_i \\, \\$_i = 0, \\qquad
    \\$_i = (s_i; \\; r_i \\times s_i),

with s_i the unit axis and r_i a point of joint i in the fixed frame at A
(columns in loop order A, B, C, ...). :func:`compute_loop_jacobian` takes J from
Pinocchio's constraint Jacobian of the closure weld. Splitting the columns into
active and passive joints (Eq. 9), :math:`J_a \\dot\\theta_a + J_p \\dot\\theta_p = 0`,
so for an invertible 6 x 6 J_p (Eq. 10)

.. math:: \\dot\\theta_p = -J_p^{-1} J_a \\dot\\theta_a .

The end-effector twist relative to the fixed link (Eq. 15) is the sum of the
joint screws along either path between the two links; it is taken from
Pinocchio's frame Jacobian of the end-effector link in the WORLD frame.

Rank and singularity decisions use J with its linear rows divided by the
longest stick, so that they do not depend on the unit of length.
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING, NamedTuple

import eigenpy
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .errors import InputError, NotClosedError, SingularActiveSetError
from .manipulator import CLOSURE_TOLERANCE, LOOP_CONSTRAINTS, format_joint_set
from .screws import Twist, swap_halves

if TYPE_CHECKING:
    from .manipulator import KnotManipulator

#: Smallest singular value of a length-normalised J_p (or J), relative to the
#: largest, counted as non-zero.
SINGULAR_TOLERANCE = 1e-9

#: Eigen's Jacobi SVD with U and V, so that one decomposition both decides
#: singularity and solves (a 6 x 6 costs far less than numpy's call overhead).
_SVD_UV = int(eigenpy.DecompositionOptions.ComputeFullU) | int(
    eigenpy.DecompositionOptions.ComputeFullV
)

#: How many admissible active sets a singular-set error lists.
ADMISSIBLE_HINT_COUNT = 5

#: Largest number of candidate active sets :func:`admissible_active_sets` enumerates.
MAX_ACTIVE_SET_CANDIDATES = 200_000


class Mobility(NamedTuple):
    """Degrees of freedom of the closed chain.

    Attributes:
        grubler: Grubler-Kutzbach count 6 (N - 1 - j) + sum f_i = n - 6 (Eq. 1).
        instantaneous: n - rank J at the configuration, the dimension of the
            space of joint rates that keep the loop closed.
    """

    grubler: int
    instantaneous: int


def compute_loop_jacobian(
    robot: KnotManipulator, q: ArrayLike | None = None, check_closed: bool = True
) -> NDArray[np.float64]:
    """The 6 x n loop Jacobian J of Eq. 7 at q (loop order; default home).

    Pinocchio's constraint Jacobian J_c of the weld gives the velocity of the
    real cut link relative to its ghost, in the weld frame c1 and in (v; w)
    order. The paper's columns are the screws of the ghost relative to the
    real link in the fixed frame, so

    .. math:: J = P \\, (-{}^oX_{c_1}) \\, J_c \\, \\Pi,

    with :math:`{}^oX_{c_1}` the action matrix of the weld frame's placement,
    P the swap (v; w) -> (w; v) and :math:`\\Pi` the map from Pinocchio's
    velocity order to loop order. At a closed q, column i is (s_i; r_i x s_i)
    and the result does not depend on the cut.

    Args:
        robot: The manipulator.
        q: Configuration in loop order (default home) [rad].
        check_closed: Raise :class:`NotClosedError` if q does not close the
            loop. With False, an open q gives the Jacobian of the cut tree's
            ghost-minus-real twist, which depends on the cut (useful inside
            solvers; the closure error's exact derivative is
            :func:`compute_closure_error_jacobian`).
    """
    robot.update_kinematics(q)
    if check_closed:
        norm = robot.current_closure_error_norm()
        if not norm <= CLOSURE_TOLERANCE:
            raise NotClosedError(norm, CLOSURE_TOLERANCE)
    jacobian = pin.getConstraintJacobian(
        robot.model, robot.data, robot.constraint_model, robot.constraint_data
    )
    oMc1 = (
        robot.data.oMi[robot.constraint_model.joint1_id] * robot.constraint_model.joint1_placement
    )
    to_paper = -swap_halves(oMc1.toActionMatrix())
    return np.asarray(to_paper @ jacobian[:, robot.velocity_columns()], dtype=float)


def compute_closure_error_jacobian(
    robot: KnotManipulator, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Exact derivative of :meth:`KnotManipulator.closure_error` with respect to q.

    With :math:`e = \\log_6({}^{c_1}M_{c_2})` and J_c the constraint Jacobian,

    .. math::

        \\frac{\\partial e}{\\partial q} = J_{\\log_6}\\big(({}^{c_1}M_{c_2})^{-1}\\big) \\, J_c,

    returned with rows (angular; linear) and columns in loop order. At a
    closed configuration the log Jacobian is the identity.
    """
    robot.update_kinematics(q)
    jacobian = pin.getConstraintJacobian(
        robot.model, robot.data, robot.constraint_model, robot.constraint_data
    )
    derivative = pin.Jlog6(robot.constraint_data.c1Mc2.inverse()) @ jacobian
    return np.asarray(swap_halves(derivative)[:, robot.velocity_columns()], dtype=float)


def normalise_lengths(jacobian: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """J with its linear rows (3..5) divided by a length: unit-free rank decisions."""
    scaled = np.array(jacobian, dtype=float)
    scaled[3:6] /= length
    return scaled


def _check_active_rates(robot: KnotManipulator, active_rates: ArrayLike) -> NDArray[np.float64]:
    return robot.check_active_vector(active_rates, "active_rates", "rates", "rad/s")


def _solve_passive(
    robot: KnotManipulator, jacobian: NDArray[np.float64], rates: NDArray[np.float64]
) -> NDArray[np.float64]:
    # Decompose the length-normalised system D J_p x = -D J_a rates (same solution x).
    scaled = normalise_lengths(jacobian, robot.knot.scale)
    svd = eigenpy.HhJacobiSVD(scaled[:, robot.passive_columns], _SVD_UV)
    sigma = svd.singularValues()
    if sigma[-1] <= SINGULAR_TOLERANCE * sigma[0]:
        admissible = admissible_active_sets_from_jacobian(
            robot, jacobian, limit=ADMISSIBLE_HINT_COUNT
        )
        raise SingularActiveSetError(robot.active, float(sigma[-1] / sigma[0]), admissible)
    with np.errstate(over="ignore", invalid="ignore"):
        passive = np.asarray(svd.solve(-(scaled[:, robot.active_columns] @ rates)), dtype=float)
    if not np.isfinite(passive).all():
        raise InputError(
            "active_rates", rates.tolist(), "rates small enough that the passive rates stay finite"
        )
    return passive


def compute_passive_rates(
    robot: KnotManipulator, active_rates: ArrayLike, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Passive joint rates theta_p = -J_p^{-1} J_a theta_a (Eq. 10) [rad/s].

    Args:
        robot: The manipulator.
        active_rates: Rates of the active joints, in ascending loop order [rad/s].
        q: A closed configuration in loop order (default home) [rad].

    Returns:
        Rates of the passive joints in ascending loop order (DEFGHI for the trefoil).

    Raises:
        NotClosedError: If q does not close the loop.
        SingularActiveSetError: If J_p is singular at q.
    """
    rates = _check_active_rates(robot, active_rates)
    return _solve_passive(robot, compute_loop_jacobian(robot, q), rates)


def compute_joint_rates(
    robot: KnotManipulator, active_rates: ArrayLike, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """All n joint rates in loop order, active ones as given [rad/s]."""
    rates = _check_active_rates(robot, active_rates)
    full = np.empty(robot.n)
    full[robot.active_columns] = rates
    full[robot.passive_columns] = _solve_passive(robot, compute_loop_jacobian(robot, q), rates)
    return full


def compute_end_effector_twist(
    robot: KnotManipulator, active_rates: ArrayLike, q: ArrayLike | None = None
) -> Twist:
    """Twist of the end-effector link relative to the fixed link (Eq. 15).

    .. math:: {}^0\\$^{e} = J_e \\dot\\theta,

    with J_e Pinocchio's WORLD-frame Jacobian of the end-effector link (the
    screws along the tree path from the root to that link) and the joint
    rates of :func:`compute_joint_rates`.
    """
    theta_dot = compute_joint_rates(robot, active_rates, q)
    jacobian = pin.getFrameJacobian(robot.model, robot.data, robot.end_effector_frame, pin.WORLD)
    twist = swap_halves(jacobian)[:, robot.velocity_columns()] @ theta_dot
    return Twist.from_vector(twist, length_scale=robot.knot.scale)


def compute_mobility(robot: KnotManipulator, q: ArrayLike | None = None) -> Mobility:
    """Grubler-Kutzbach and instantaneous mobility at a closed q (default home).

    For N = j = n links and revolute joints (f_i = 1), Eq. 1 gives
    6 (N - 1 - j) + j = n - 6. The instantaneous mobility n - rank J can
    exceed it where the loop Jacobian loses rank.
    """
    jacobian = compute_loop_jacobian(robot, q)
    sigma = np.linalg.svd(normalise_lengths(jacobian, robot.knot.scale), compute_uv=False)
    rank = int(np.sum(sigma > SINGULAR_TOLERANCE * sigma[0]))
    n = robot.n
    return Mobility(grubler=6 * (n - 1 - n) + n, instantaneous=n - rank)


def admissible_active_sets_from_jacobian(
    robot: KnotManipulator, jacobian: NDArray[np.float64], limit: int | None = None
) -> list[str]:
    """Active sets (n - 6 joints) whose 6 x 6 J_p is invertible for this loop Jacobian."""
    n = robot.n
    if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int) or limit < 1):
        raise InputError("limit", limit, "None or a positive integer")
    count = math.comb(n, LOOP_CONSTRAINTS)
    if count > MAX_ACTIVE_SET_CANDIDATES and limit is None:
        raise InputError(
            "robot",
            robot,
            f"a knot with at most {MAX_ACTIVE_SET_CANDIDATES} candidate active sets "
            f"(n = {n} has C({n}, 6) = {count}); pass limit= to stop after the first few",
        )
    scaled = normalise_lengths(jacobian, robot.knot.scale)
    found: list[str] = []
    batch: list[tuple[int, ...]] = []

    def flush() -> None:
        blocks = scaled[:, np.array(batch)].transpose(1, 0, 2)
        sigma = np.linalg.svd(blocks, compute_uv=False)
        for passive, s in zip(batch, sigma, strict=True):
            if s[-1] > SINGULAR_TOLERANCE * s[0] and (limit is None or len(found) < limit):
                found.append(format_joint_set(robot.knot, set(range(n)) - set(passive)))
        batch.clear()

    # Enumerate active sets in lexicographic order (passive sets in reverse).
    for active in itertools.combinations(range(n), n - LOOP_CONSTRAINTS):
        batch.append(tuple(i for i in range(n) if i not in active))
        if len(batch) == 4096:
            flush()
            if limit is not None and len(found) >= limit:
                return found
    if batch:
        flush()
    return found


def admissible_active_sets(
    robot: KnotManipulator, q: ArrayLike | None = None, limit: int | None = None
) -> list[str]:
    """Every active set of n - 6 joints whose J_p is invertible at the closed q.

    For the trefoil that is 924 candidates (12 choose 6); each is returned as a
    string of labels such as "ABCJKL", in lexicographic order.

    Args:
        robot: The manipulator.
        q: A closed configuration (default home).
        limit: Stop after this many (default: all).
    """
    return admissible_active_sets_from_jacobian(robot, compute_loop_jacobian(robot, q), limit)


def default_active_set(robot: KnotManipulator) -> tuple[int, ...]:
    """The default actuation: the joints nearest the fixed link, if admissible at home.

    Otherwise the first admissible set in lexicographic label order.
    """
    from .manipulator import _nearest_joints, parse_active

    nearest = _nearest_joints(robot.n, robot.fixed_link)
    jacobian = compute_loop_jacobian(robot, None)
    passive = [i for i in range(robot.n) if i not in nearest]
    sigma = np.linalg.svd(
        normalise_lengths(jacobian[:, passive], robot.knot.scale), compute_uv=False
    )
    if sigma[-1] > SINGULAR_TOLERANCE * sigma[0]:
        return nearest
    loop_sigma = np.linalg.svd(normalise_lengths(jacobian, robot.knot.scale), compute_uv=False)
    if loop_sigma[-1] <= SINGULAR_TOLERANCE * loop_sigma[0]:
        return nearest  # rank J < 6 at home: no choice of actives has an invertible J_p
    first = admissible_active_sets_from_jacobian(robot, jacobian, limit=1)
    if not first:
        return nearest
    return parse_active(robot.knot, first[0])

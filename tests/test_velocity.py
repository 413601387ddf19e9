"""Velocity analysis: Pinocchio's constraint Jacobian against independent derivations."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lkm_pin
from lkm_pin.errors import ActiveSetError, InputError, NotClosedError, SingularActiveSetError
from reference import CLOSING_DIMENSIONS, EXACT, paper_jacobian, poe_reference

#: Central-difference step [rad] and the agreement expected of it (O(h^2) truncation).
FD_STEP = 1e-6
FD_TOLERANCE = 1e-8

PAPER_ACTIVE = [0, 1, 2, 9, 10, 11]
PAPER_PASSIVE = [3, 4, 5, 6, 7, 8]


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_loop_jacobian_equals_eq5_screws(dims):
    """At home Pinocchio's constraint Jacobian, mapped to (w; v_O), is the paper's Eq. 7."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(*dims))
    np.testing.assert_allclose(
        robot.loop_jacobian(), paper_jacobian(*dims), rtol=0, atol=EXACT * max(dims)
    )


@pytest.mark.parametrize("cut", range(12))
def test_loop_jacobian_matches_moved_screws_at_random_q(paper_knot, rng, cut):
    """At random q the loop Jacobian's columns are the joints' moved screws (PoE from vertices)."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, 12)
        _, columns = poe_reference(paper_knot, q, cut)
        np.testing.assert_allclose(
            robot.loop_jacobian(q, check_closed=False), columns, rtol=0, atol=EXACT * 150
        )


@pytest.mark.parametrize("cut", range(12))
def test_closure_error_matches_product_of_exponentials(paper_knot, rng, cut):
    """The constraint's 6D error log6(c1Mc2) equals the PoE chain's, for every cut."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, 12)
        error, _ = poe_reference(paper_knot, q, cut)
        np.testing.assert_allclose(robot.closure_error(q), error, rtol=0, atol=EXACT * 150)


@pytest.mark.parametrize("cut", [0, 5, 11])
@pytest.mark.parametrize("seed", range(4))
def test_closure_error_jacobian_matches_central_differences(paper_knot, cut, seed):
    """Jlog6 @ constraint Jacobian is the derivative of the log6 closure error (central FD)."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
    q = np.random.default_rng(seed).uniform(-0.8, 0.8, 12)
    analytic = robot.closure_error_jacobian(q)
    numeric = np.zeros((6, 12))
    for i in range(12):
        step = np.zeros(12)
        step[i] = FD_STEP
        plus, _ = poe_reference(paper_knot, q + step, cut)
        minus, _ = poe_reference(paper_knot, q - step, cut)
        numeric[:, i] = (plus - minus) / (2 * FD_STEP)
    scale = np.array([1, 1, 1, 150, 150, 150])[:, None]
    np.testing.assert_allclose(analytic / scale, numeric / scale, rtol=0, atol=FD_TOLERANCE)


def test_closure_error_jacobian_is_loop_jacobian_when_closed(paper_robot):
    """At a closed configuration d(error)/dq equals the loop Jacobian up to the weld frame."""
    J = paper_robot.loop_jacobian()
    D = paper_robot.closure_error_jacobian()
    # The weld frame sits at the cut joint F with the fixed frame's orientation;
    # the error is the real link relative to the ghost: minus J, with the
    # reference point moved from A to F (v_F = v_O + w x F).
    F = paper_robot.knot.vertices[5]
    expected = -np.vstack([J[:3], J[3:] + np.cross(J[:3].T, F).T])
    np.testing.assert_allclose(D, expected, rtol=0, atol=EXACT * 150)


@pytest.mark.parametrize("cut", range(12))
def test_results_are_identical_for_every_cut(paper_knot, paper_robot, cut):
    """Loop Jacobian, rates, twist and mobility do not depend on where the tree is cut."""
    robot = lkm_pin.KnotManipulator(paper_knot, active="ABCJKL", cut=cut)
    rates = [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(robot.loop_jacobian(), paper_robot.loop_jacobian(), atol=1e-12)
    np.testing.assert_allclose(robot.joint_rates(rates), paper_robot.joint_rates(rates), atol=1e-10)
    np.testing.assert_allclose(
        robot.end_effector_twist(rates).vector,
        paper_robot.end_effector_twist(rates).vector,
        atol=1e-9,
    )
    assert robot.mobility() == paper_robot.mobility()


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_joint_rates_satisfy_loop_closure(dims, rng):
    """J theta_dot = 0 with J from Eq. 5, for random active rates (Eq. 6, 9)."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(*dims), active="ABCJKL")
    rates = rng.normal(size=6)
    theta_dot = robot.joint_rates(rates)
    np.testing.assert_array_equal(theta_dot[PAPER_ACTIVE], rates)
    residual = paper_jacobian(*dims) @ theta_dot
    assert np.linalg.norm(residual) <= EXACT * max(dims) * np.linalg.norm(theta_dot)


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_end_effector_twist_is_sum_of_screws_on_either_path(dims, rng):
    """Eq. 15: the twist of link 6 is sum_{A..F} and also -sum_{G..L} of rate times screw."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(*dims), active="ABCJKL", end_effector_link=6)
    J = paper_jacobian(*dims)
    rates = rng.normal(size=6)
    theta_dot = robot.joint_rates(rates)
    twist = robot.end_effector_twist(rates).vector
    tol = EXACT * max(dims) * np.linalg.norm(theta_dot)
    np.testing.assert_allclose(twist, J[:, :6] @ theta_dot[:6], atol=tol)
    np.testing.assert_allclose(twist, -J[:, 6:] @ theta_dot[6:], atol=tol)


def _closed_batch(robot, count, rng):
    """Home and count - 1 closed configurations near it, as a (count, n) array."""
    rows = [np.zeros(robot.n)]
    while len(rows) < count:
        try:
            rows.append(robot.solve_closure(rng.uniform(-0.3, 0.3, robot.n - 6)))
        except lkm_pin.ClosureError:
            continue
    return np.array(rows)


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_batches_of_rates_and_twists_follow_the_moved_screws(dims, rng):
    """(k, 6) rates at (k, 12) closed q: each row closes its PoE screws and sums A..F (Eq. 15)."""
    knot = lkm_pin.trefoil(*dims)
    robot = lkm_pin.KnotManipulator(knot, active="ABCJKL", end_effector_link=6)
    Q = _closed_batch(robot, 4, rng)
    R = rng.normal(size=(4, 6))
    theta = robot.joint_rates(R, Q)
    passive = robot.passive_rates(R, Q)
    twists = robot.end_effector_twists(R, Q)
    assert theta.shape == (4, 12) and passive.shape == (4, 6) and twists.shape == (4, 6)
    np.testing.assert_array_equal(theta[:, PAPER_ACTIVE], R)
    np.testing.assert_array_equal(passive, theta[:, PAPER_PASSIVE])
    for t in range(4):
        _, J = poe_reference(knot, Q[t], 5)
        tol = EXACT * max(dims) * np.linalg.norm(theta[t])
        assert np.linalg.norm(J @ theta[t]) <= tol
        np.testing.assert_allclose(twists[t], J[:, :6] @ theta[t, :6], rtol=0, atol=tol)


@pytest.mark.parametrize(
    ("rates", "q", "error", "match"),
    [
        (np.ones((3, 6)), np.zeros((2, 12)), InputError, "one configuration per row"),
        (np.ones((2, 6)), np.zeros((2, 11)), InputError, "finite joint angles"),
        (np.ones((2, 5)), np.zeros((2, 12)), InputError, "ABCJKL"),
        (
            np.ones((2, 6)),
            np.array([np.zeros(12), np.r_[0, 0, 0, 0.1, np.zeros(8)]]),
            NotClosedError,
            "does not close",
        ),
    ],
)
@pytest.mark.parametrize("method", ["joint_rates", "passive_rates", "end_effector_twists"])
def test_bad_batches_are_rejected(paper_robot, method, rates, q, error, match):
    """A batch with mismatched rows, wrong widths or an open row raises, naming the problem."""
    with pytest.raises(error, match=match):
        getattr(paper_robot, method)(rates, q)


def test_mobility_at_home(paper_robot):
    """Eq. 1 gives 6; the loop Jacobian has rank 6 at home, so 6 instantaneous too."""
    mobility = paper_robot.mobility()
    assert mobility == (6, 6)
    assert (mobility.grubler, mobility.instantaneous) == (6, 6)
    assert np.linalg.matrix_rank(paper_jacobian(150, 100, 50)) == 6


def _independent_admissible(J: np.ndarray) -> list[str]:
    labels = "ABCDEFGHIJKL"
    scaled = J.copy()
    scaled[3:] /= 150.0
    found = []
    for active in itertools.combinations(range(12), 6):
        passive = [i for i in range(12) if i not in active]
        if np.linalg.matrix_rank(scaled[:, passive], tol=1e-9) == 6:
            found.append("".join(labels[i] for i in active))
    return found


def test_admissible_active_sets_at_home(paper_robot):
    """The admissible sets are exactly those with a rank-6 complement in Eq. 7 (748 of 924)."""
    sets = paper_robot.admissible_active_sets()
    expected = _independent_admissible(paper_jacobian(150, 100, 50))
    assert sets == expected
    assert "ABCJKL" in sets
    assert len(sets) == 748


def test_singular_active_set_is_reported(paper_knot):
    """An active set whose J_p is singular raises an error listing admissible sets."""
    # Passive joints A, B, D, E, G, J have no y axis: the w_y row of J_p is zero.
    robot = lkm_pin.KnotManipulator(paper_knot, active="CFHIKL")
    with pytest.raises(SingularActiveSetError) as info:
        robot.passive_rates([1, 0, 0, 0, 0, 0])
    message = str(info.value)
    assert "singular" in message and "CFHIKL" in message
    assert info.value.admissible
    for other in info.value.admissible:
        assert other in message
        candidate = lkm_pin.KnotManipulator(paper_knot, active=other)
        assert np.isfinite(candidate.passive_rates(np.ones(6))).all()


@pytest.mark.parametrize(
    "rates", [[1, 2, 3, 4, 5], [1, 2, 3, 4, 5, 6, 7], [1, 2, np.nan, 4, 5, 6], "abcdef"]
)
def test_bad_active_rates_are_rejected(paper_robot, rates):
    """Rates of the wrong length or non-finite are an InputError naming the active set."""
    with pytest.raises(InputError, match="ABCJKL"):
        paper_robot.passive_rates(rates)


@pytest.mark.parametrize(
    "active", ["ABCJK", "ABCJKLM", "ABCJKK", "ABCJKZ", 42, ["A", 1, "C", "J", "K", 99]]
)
def test_bad_active_sets_are_rejected(paper_knot, active):
    """Unknown, repeated or too few/many active joints are an ActiveSetError."""
    with pytest.raises(ActiveSetError, match="6 distinct joints"):
        lkm_pin.KnotManipulator(paper_knot, active=active)


@pytest.mark.parametrize(
    "active", ["A B C J K L", "A,B,C,J,K,L", ["L", "K", "J", "C", "B", "A"], [0, 1, 2, 9, 10, 11]]
)
def test_active_set_forms_are_equivalent(paper_knot, active):
    """Labels as a string, a list or indices, in any order, name the same set."""
    assert lkm_pin.KnotManipulator(paper_knot, active=active).active == "ABCJKL"


def test_unclosed_configuration_is_rejected(paper_robot):
    """Velocity analysis at a q that breaks the loop raises NotClosedError."""
    q = np.zeros(12)
    q[3] = 0.1
    with pytest.raises(NotClosedError, match="does not close"):
        paper_robot.passive_rates(np.ones(6), q)


@pytest.mark.parametrize("q", [np.zeros(11), np.full(12, np.inf), [[0.0] * 12]])
def test_bad_configuration_is_rejected(paper_robot, q):
    """A configuration of the wrong shape or with non-finite angles is an InputError."""
    with pytest.raises(InputError, match="12 finite joint angles"):
        paper_robot.loop_jacobian(q)


def test_default_active_set_is_the_papers(paper_knot):
    """With no active set given, the trefoil is actuated at ABCJKL (next to the fixed link)."""
    assert lkm_pin.KnotManipulator(paper_knot).active == "ABCJKL"


@settings(max_examples=40, deadline=None)
@given(
    b=st.floats(min_value=0.1, max_value=1000.0),
    ratio=st.floats(min_value=0.02, max_value=1.98).filter(lambda r: abs(r - 1.0) > 0.02),
)
def test_loop_jacobian_equals_eq5_for_any_closing_trefoil(b, ratio):
    """Property: for every closing (a, b, c) = (2b - c, b, c), Pinocchio's J is Eq. 7."""
    c = ratio * b
    a = 2 * b - c
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(a, b, c))
    np.testing.assert_allclose(
        robot.loop_jacobian(), paper_jacobian(a, b, c), rtol=0, atol=EXACT * max(a, b, c)
    )
    assert robot.mobility() == (6, 6)

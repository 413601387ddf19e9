"""KnotManipulator: fixed and end-effector links, index maps, closed configurations, inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lkm_pin
from lkm_pin.errors import InputError, KnotGeometryError
from reference import EXACT, paper_jacobian, poe_reference

DIMS = (1.3, 0.8, 0.3)


@pytest.mark.parametrize("fixed", range(12))
@pytest.mark.parametrize("cut", [None, 0, 7])
def test_any_fixed_link_gives_the_papers_screws(fixed, cut):
    """With any link fixed (frame still at A), the home loop Jacobian is Eq. 7."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(*DIMS), fixed_link=fixed, cut=cut)
    assert robot.fixed_link == fixed
    np.testing.assert_allclose(robot.loop_jacobian(), paper_jacobian(*DIMS), atol=EXACT)
    assert robot.mobility() == (6, 6)


@pytest.mark.parametrize(("fixed", "ee"), [(0, 6), (0, 3), (2, 9), (5, 4), (11, 1)])
def test_end_effector_twist_for_any_fixed_and_end_effector_link(fixed, ee, rng):
    """The twist of link e relative to link f sums the screws of joints f, f+1, ..., e-1."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(*DIMS), fixed_link=fixed, end_effector_link=ee)
    rates = rng.normal(size=6)
    theta = robot.joint_rates(rates)
    path = [(fixed + t) % 12 for t in range((ee - fixed) % 12)]
    expected = paper_jacobian(*DIMS)[:, path] @ theta[path]
    np.testing.assert_allclose(robot.end_effector_twist(rates).vector, expected, atol=1e-9)


def _closed_configurations(robot, count, seed):
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        try:
            found.append(robot.solve_closure(rng.uniform(-0.3, 0.3, 6)))
        except lkm_pin.ClosureError:
            continue
    return found


def test_velocity_analysis_away_from_home_is_cut_independent(paper_knot):
    """At closed configurations away from home, every cut gives the same J, rates and twist."""
    reference = lkm_pin.KnotManipulator(paper_knot)
    rates = np.arange(1.0, 7.0)
    for q in _closed_configurations(reference, 3, seed=4):
        J = reference.loop_jacobian(q)
        _, columns = poe_reference(paper_knot, q, 5)
        np.testing.assert_allclose(J, columns, atol=EXACT * 150)
        assert np.linalg.norm(J @ reference.joint_rates(rates, q)) < 1e-9 * 150 * 100
        for cut in range(12):
            robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
            np.testing.assert_allclose(robot.loop_jacobian(q), J, atol=1e-9)
            np.testing.assert_allclose(
                robot.joint_rates(rates, q), reference.joint_rates(rates, q), atol=1e-8
            )
            np.testing.assert_allclose(
                robot.end_effector_twist(rates, q).vector,
                reference.end_effector_twist(rates, q).vector,
                atol=1e-6,
            )


def test_loop_jacobian_refuses_an_open_configuration(paper_robot):
    """By default the loop Jacobian needs a closed q (elsewhere it depends on the cut)."""
    q = np.zeros(12)
    q[3] = 0.3
    with pytest.raises(lkm_pin.NotClosedError):
        paper_robot.loop_jacobian(q)
    assert paper_robot.loop_jacobian(q, check_closed=False).shape == (6, 12)


def test_pinocchio_index_maps_round_trip(paper_robot, rng):
    """to_pinocchio / from_pinocchio are inverse for angles in (-pi, pi)."""
    q = rng.uniform(-3.0, 3.0, 12)
    np.testing.assert_allclose(paper_robot.from_pinocchio(paper_robot.to_pinocchio(q)), q)
    assert paper_robot.model.nq == 24  # continuous joints: (cos, sin) each
    limited = lkm_pin.KnotManipulator(paper_robot.knot, joint_limits=(-3.1, 3.1))
    assert limited.model.nq == 12
    np.testing.assert_allclose(limited.from_pinocchio(limited.to_pinocchio(q)), q)


def test_joint_positions_at_home_are_the_vertices(paper_robot, paper_knot):
    """Pinocchio's joint placements at home are the lattice vertices, in loop order."""
    np.testing.assert_allclose(paper_robot.joint_positions(), paper_knot.vertices, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fixed_link": 12}, "link index 0..11"),
        ({"fixed_link": -1}, "link index 0..11"),
        ({"fixed_link": True}, "link index 0..11"),
        ({"end_effector_link": 0}, "other than the fixed link"),
        ({"end_effector_link": 2.5}, "link index"),
        ({"cut": "Z"}, "joint label"),
        ({"cut": 12}, "joint label"),
        ({"link_radius": -1.0}, "positive finite"),
        ({"joint_radius": math.nan}, "positive finite"),
        ({"density": 0.0}, "positive finite"),
        ({"density": 1e308}, "finite and non-zero"),
        ({"link_radius": 1e200}, "finite and non-zero"),
        ({"joint_limits": "abc"}, "joint_limits"),
        ({"joint_limits": {"A": "x"}}, "joint_limits"),
        ({"joint_limits": [[-1, 1]] * 11}, "joint_limits"),
    ],
)
def test_bad_manipulator_options_are_rejected(paper_knot, kwargs, match):
    """Each bad option is an InputError that names what would be valid."""
    with pytest.raises(InputError, match=match):
        lkm_pin.KnotManipulator(paper_knot, **kwargs)


@pytest.mark.parametrize("q", [["0"] * 12, np.zeros(12, dtype=complex), [True] * 12, "q" * 12])
def test_non_real_configurations_are_rejected(paper_robot, q):
    """Strings, booleans and complex numbers are not joint angles."""
    with pytest.raises(InputError, match="finite joint angles"):
        paper_robot.closure_error(q)


def test_huge_rates_do_not_return_nan(paper_robot):
    """Rates whose passive rates overflow are refused rather than returned as nan."""
    with pytest.raises(InputError, match="finite"):
        paper_robot.passive_rates(np.full(6, 1e308))


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e6])
def test_units_do_not_change_the_analysis(scale):
    """Scaling all lengths scales the linear rows and nothing else."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(150 * scale, 100 * scale, 50 * scale))
    J = robot.loop_jacobian()
    np.testing.assert_allclose(J[3:] / scale, paper_jacobian(150, 100, 50)[3:], atol=1e-9)
    np.testing.assert_allclose(
        robot.passive_rates(np.arange(1.0, 7.0)), [-6.5, 2, -10.5, 1.5, -9, 1.5], atol=1e-9
    )


@pytest.mark.parametrize("dims", [(1.5e12, 1e12, 5e11), (1.5e-9, 1e-9, 5e-10)])
def test_extreme_sizes_are_rejected_clearly(dims):
    """Coordinates far outside the supported range get a KnotGeometryError naming it."""
    with pytest.raises(KnotGeometryError, match="choose another unit"):
        lkm_pin.trefoil(*dims)


def test_labels_with_spaces_are_rejected():
    """Labels must not contain spaces or commas (active sets are written with them)."""
    square = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)]
    with pytest.raises(KnotGeometryError, match="without spaces or commas"):
        lkm_pin.LatticeKnot.from_vertices(square, labels=["A", "B C", "D", "E"])

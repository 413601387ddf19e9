"""KnotManipulator: fixed and end-effector links, index maps, closed configurations, inputs."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin.errors import InputError, KnotGeometryError
from lkm_pin.knots import catalog
from lkm_pin.model import loop as loop_module
from reference import (
    EXACT,
    expected_world_inertias,
    joint_positions,
    link_motion,
    paper_jacobian,
    poe_reference,
    stick_distances,
    world_inertias,
)

DIMS = (1.3, 0.8, 0.3)

#: Catalogue knots with an admissible active set at home (12, 12 and 14 sticks).
LOOPS = ["trefoil", "trefoil_mirror", "figure_eight"]

#: Options that replace can change on the loop model it has (see test_replace_*).
REUSED_OPTIONS = ["active", "joint_limits", "link_radius", "joint_radius", "density", "all"]

#: Capsule distances of one geometry at two radii: the same coal computation, so
#: they differ by 2 (r' - r) up to rounding (relative to the knot size).
RADIUS_SHIFT_TOLERANCE = 1e-12

#: Coal's capsule distance against the segment distance of reference.py (as in
#: test_interference).
CAPSULE_TOLERANCE = 1e-6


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


@pytest.mark.parametrize("cut", range(12))
def test_velocity_analysis_away_from_home_is_cut_independent(paper_knot, paper_robot, cut):
    """At closed configurations away from home, every cut gives the same J, rates and twist."""
    robot = lkm_pin.KnotManipulator(paper_knot, cut=cut)
    rates = np.arange(1.0, 7.0)
    for q in _closed_configurations(paper_robot, 3, seed=4):
        J = paper_robot.loop_jacobian(q)
        _, columns = poe_reference(paper_knot, q, 5)
        np.testing.assert_allclose(J, columns, atol=EXACT * 150)
        assert np.linalg.norm(J @ paper_robot.joint_rates(rates, q)) < 1e-9 * 150 * 100
        np.testing.assert_allclose(robot.loop_jacobian(q), J, atol=1e-9)
        np.testing.assert_allclose(
            robot.joint_rates(rates, q), paper_robot.joint_rates(rates, q), atol=1e-8
        )
        np.testing.assert_allclose(
            robot.end_effector_twist(rates, q).vector,
            paper_robot.end_effector_twist(rates, q).vector,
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


@pytest.mark.parametrize(("fixed", "ee"), [(0, 6), (0, 3), (2, 9), (5, 4), (11, 1)])
@pytest.mark.parametrize("cut", [None, 0, 7])
def test_placements_match_products_of_exponentials(fixed, ee, cut, rng):
    """Joint positions (any q) and the end-effector's motion from home (closed q) are PoE's."""
    knot = lkm_pin.trefoil(*DIMS)
    robot = lkm_pin.KnotManipulator(knot, fixed_link=fixed, end_effector_link=ee, cut=cut)
    tree_cut = robot.labels.index(robot.cut)
    q_open = rng.uniform(-np.pi, np.pi, 12)
    np.testing.assert_allclose(
        robot.joint_positions(q_open),
        joint_positions(knot, q_open, fixed, tree_cut),
        rtol=0,
        atol=EXACT * knot.scale,
    )
    q = _closed_configurations(robot, 1, seed=fixed)[0]
    moved = robot.end_effector_placement(q) * robot.end_effector_placement().inverse()
    np.testing.assert_allclose(
        moved.homogeneous,
        link_motion(knot, q, fixed, ee).homogeneous,
        rtol=0,
        atol=EXACT * knot.scale,
    )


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
    with pytest.raises(KnotGeometryError, match="without spaces, commas or control characters"):
        lkm_pin.LatticeKnot.from_vertices(square, labels=["A", "B C", "D", "E"])


def _forbid_urdf(monkeypatch):
    """From here on, emitting or parsing URDF text raises AssertionError."""

    def forbidden(*args, **kwargs):
        raise AssertionError("URDF text was emitted or parsed")

    monkeypatch.setattr(loop_module, "build_urdf", forbidden)
    monkeypatch.setattr(pin, "buildModelFromXML", forbidden)
    monkeypatch.setattr(pin, "buildGeomFromUrdfString", forbidden)


def _home_screws(knot):
    """The 6 x n joint screws (s; r x s) at home, by products of exponentials from the vertices."""
    return poe_reference(knot, np.zeros(knot.n), 0)[1]


def _another_admissible_set(knot, current):
    """The first active set (lexicographic) other than current with a rank-6 J_p at home."""
    scaled = _home_screws(knot)
    scaled[3:] /= knot.scale
    for active in itertools.combinations(range(knot.n), knot.n - 6):
        passive = [i for i in range(knot.n) if i not in active]
        if active != current and np.linalg.matrix_rank(scaled[:, passive], tol=1e-9) == 6:
            return active
    raise AssertionError(f"{knot.name} has no admissible active set at home")


def _configuration(robot, where, rng):
    """Home, or a closed configuration away from it."""
    if where == "home":
        return np.zeros(robot.n)
    while True:
        try:
            return robot.solve_closure(rng.uniform(-0.3, 0.3, robot.n - 6))
        except lkm_pin.ClosureError:
            continue


@pytest.mark.parametrize("name", LOOPS)
def test_set_active_reuses_the_loop_model(name, monkeypatch, rng):
    """set_active changes the actuation only: no URDF, the same loop model, rates close the loop."""
    knot = catalog.get(name)
    robot = lkm_pin.KnotManipulator(knot)
    loop = robot.loop
    active = _another_admissible_set(knot, robot.active_indices)
    _forbid_urdf(monkeypatch)
    with pytest.raises(AssertionError, match="URDF text"):
        lkm_pin.KnotManipulator(knot)  # the guard is live
    robot.set_active([knot.labels[i] for i in active])
    assert robot.loop is loop
    assert robot.active_indices == active
    assert robot.passive_indices == tuple(i for i in range(knot.n) if i not in active)
    rates = rng.normal(size=knot.n - 6)
    theta = robot.joint_rates(rates)
    np.testing.assert_array_equal(theta[list(active)], rates)
    residual = _home_screws(knot) @ theta
    assert np.linalg.norm(residual) <= EXACT * knot.scale * np.linalg.norm(theta)


@pytest.mark.parametrize("name", LOOPS)
@pytest.mark.parametrize("option", REUSED_OPTIONS)
def test_replace_reuses_the_loop_model(name, option, monkeypatch):
    """Replacing active, limits, radii or density parses no URDF, keeps the weld, applies it."""
    knot = catalog.get(name)
    robot = lkm_pin.KnotManipulator(knot)
    label = knot.labels[3]
    values = {
        "active": _another_admissible_set(knot, robot.active_indices),
        "joint_limits": {label: (-0.5, 1.0)},
        "link_radius": 1.5 * robot.link_radius,
        "joint_radius": 3.0 * robot.joint_radius,
        "density": 1200.0,
    }
    options = values if option == "all" else {option: values[option]}
    before = (robot.active_indices, robot.joint_limits, robot.link_radius, robot.joint_radius)
    _forbid_urdf(monkeypatch)
    with pytest.raises(AssertionError, match="URDF text"):
        robot.replace(cut=knot.labels[0])  # the guard is live: a new cut needs a new tree
    new = robot.replace(**options)
    assert new.weld is robot.weld and new.knot is robot.knot
    assert new.joint_ids == robot.joint_ids and new.cut == robot.cut
    limits = robot.joint_limits
    if "joint_limits" in options:
        limits[3] = (-0.5, 1.0)
    assert new.active_indices == tuple(options.get("active", robot.active_indices))
    np.testing.assert_array_equal(new.joint_limits, limits)
    assert new.link_radius == options.get("link_radius", robot.link_radius)
    assert new.joint_radius == options.get("joint_radius", robot.joint_radius)
    assert new.loop.density == options.get("density", 2700.0)
    outside = np.zeros(knot.n)
    outside[3] = 1.2
    expected = [f"{label}=1.2 not in [-0.5, 1]"] if "joint_limits" in options else []
    assert new.limit_violations(outside) == expected
    # The original is untouched.
    assert (robot.active_indices, robot.link_radius, robot.joint_radius) == (
        before[0],
        before[2],
        before[3],
    )
    np.testing.assert_array_equal(robot.joint_limits, before[1])
    assert robot.limit_violations(outside) == []
    np.testing.assert_allclose(
        new.loop_jacobian(), _home_screws(knot), rtol=0, atol=EXACT * knot.scale
    )


@pytest.mark.parametrize("name", LOOPS)
@pytest.mark.parametrize("factor", [0.5, 2.0, 4.0])
@pytest.mark.parametrize("where", ["home", "moved"])
def test_replace_link_radius_moves_the_clearance_by_twice_the_change(name, factor, where, rng):
    """The capsules are rebuilt: the clearance falls by exactly 2 (r' - r), as the axes say."""
    knot = catalog.get(name)
    robot = lkm_pin.KnotManipulator(knot)
    q = _configuration(robot, where, rng)
    radius = factor * robot.link_radius
    new = robot.replace(link_radius=radius)
    before, after = robot.clearance(q), new.clearance(q)
    assert after.links == before.links
    assert after.distance == pytest.approx(
        before.distance - 2 * (radius - robot.link_radius),
        rel=0,
        abs=RADIUS_SHIFT_TOLERANCE * knot.scale,
    )
    axes = min(stick_distances(new, q).values())
    assert after.distance == pytest.approx(axes - 2 * radius, rel=0, abs=CAPSULE_TOLERANCE)


def _assert_inertias_equal(got, expected):
    scale = max(float(np.abs(inertia.matrix()).max()) for inertia in expected)
    for a, b in zip(got, expected, strict=True):
        np.testing.assert_allclose(a.matrix(), b.matrix(), rtol=0, atol=EXACT * scale)


@pytest.mark.parametrize("name", LOOPS)
@pytest.mark.parametrize(
    ("factor", "density"), [(0.5, 2700.0), (2.0, 2700.0), (2.0, 7800.0), (1.0, 1000.0)]
)
def test_replace_rebuilds_the_inertias(name, factor, density):
    """After replace the inertias are the sticks' cylinders, as built from scratch and reloaded."""
    knot = catalog.get(name)
    robot = lkm_pin.KnotManipulator(knot)
    radius = factor * robot.link_radius
    new = robot.replace(link_radius=radius, density=density)
    scratch = lkm_pin.KnotManipulator(knot, link_radius=radius, density=density)
    reloaded = lkm_pin.KnotManipulator.from_urdf(new.urdf)
    assert new.link_radius == radius and new.loop.density == density
    assert (reloaded.link_radius, reloaded.loop.density) == pytest.approx((radius, density))
    for model in (new.model, scratch.model, reloaded.model):
        _assert_inertias_equal(
            world_inertias(model), expected_world_inertias(model, knot, radius, density)
        )
    _assert_inertias_equal(list(new.model.inertias), list(scratch.model.inertias))
    _assert_inertias_equal(list(reloaded.model.inertias), list(new.model.inertias))


@pytest.mark.parametrize(
    ("options", "expected"),
    [
        ({"joint_limits": None}, {"limits": False}),
        ({"joint_limits": None, "cut": "A"}, {"limits": False}),
        ({"active": None}, {"active": "ABCJKL"}),
        ({"link_radius": None}, {"link_radius": 2.5}),
    ],
)
def test_replace_with_none_takes_the_constructors_default(paper_knot, options, expected):
    """None in replace means what it means to the constructor (no limits, default set, radius)."""
    robot = lkm_pin.KnotManipulator(
        paper_knot, active="DEFGHI", joint_limits={"D": (-0.5, 1.0)}, link_radius=4.0
    )
    new = robot.replace(**options)
    if "limits" in expected:
        assert np.isfinite(new.joint_limits).any() == expected["limits"]
    if "active" in expected:
        assert new.active == expected["active"]
    if "link_radius" in expected:
        assert new.link_radius == pytest.approx(expected["link_radius"], rel=1e-12)

"""Link interference (coal capsules), knot preservation along tracking, joint limits."""

from __future__ import annotations

import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis import closure, interference
from lkm_pin.engine import DEFAULT_SETTINGS
from lkm_pin.errors import ClosureError, InterferenceError, StopReason, TrackingError
from reference import stick_distances

#: A direction of active motion from home along which links KL and GH collide.
TOWARD_COLLISION = np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])


def test_pairs_are_all_non_adjacent_links(paper_robot):
    """54 = 12 * 9 / 2 pairs: every pair of links that share no joint."""
    pairs = paper_robot.loop.pair_links
    assert len(pairs) == 54 and len(set(pairs)) == 54
    assert all((i - j) % 12 not in (1, 11) for i, j in pairs)


@pytest.mark.parametrize("radius", [1.0, 2.5, 10.0])
def test_clearance_matches_segment_distances(paper_knot, rng, radius):
    """The coal capsule distance is the axis distance minus 2 r, at home and at closed q."""
    robot = lkm_pin.KnotManipulator(paper_knot, link_radius=radius)
    configurations = [np.zeros(12)]
    while len(configurations) < 4:
        try:
            configurations.append(robot.solve_closure(rng.uniform(-0.2, 0.2, 6)))
        except ClosureError:
            continue
    for q in configurations:
        distances = stick_distances(robot, q)
        clearance = robot.clearance(q)
        assert clearance.distance == pytest.approx(min(distances.values()) - 2 * radius, abs=1e-6)
        assert distances[clearance.links] == pytest.approx(min(distances.values()), abs=1e-6)
        assert clearance.names == tuple(paper_knot.link_name(k) for k in clearance.links)


@pytest.mark.parametrize("active", [[0.0] * 6, [0.1, -0.05, 0.08, 0.02, -0.1, 0.06]])
def test_distances_are_per_pair_in_pair_order(paper_robot, active):
    """compute_distances lists each pair's axis distance minus 2 r, in loop.pair_links order."""
    q = paper_robot.solve_closure(active)
    distances = interference.compute_distances(paper_robot.loop, paper_robot.actuation, q)
    axes = stick_distances(paper_robot, q)
    expected = [axes[pair] - 2 * paper_robot.link_radius for pair in paper_robot.loop.pair_links]
    np.testing.assert_allclose(distances, expected, rtol=0, atol=1e-6)


def test_tied_pairs_are_decided_by_pair_order(paper_robot):
    """At home 12 pairs are 50 apart; the clearance reports the first of them, links (0, 2)."""
    axes = stick_distances(paper_robot, np.zeros(12))
    tied = sorted(pair for pair, d in axes.items() if d == pytest.approx(50.0, abs=1e-9))
    assert len(tied) == 12
    clearance = paper_robot.clearance()
    assert clearance.links == tied[0] == (0, 2) and clearance.names == ("LA", "BC")
    assert clearance.distance == pytest.approx(50.0 - 2 * paper_robot.link_radius, abs=1e-6)
    assert not clearance.touching


def test_too_large_a_radius_is_rejected_with_the_largest_that_fits(paper_knot):
    """At home the closest axes are 50 apart, so r = 25 is the limit; 26 names the pair."""
    home = stick_distances(lkm_pin.KnotManipulator(paper_knot), np.zeros(12))
    largest = min(home.values()) / 2
    assert largest == pytest.approx(25.0)
    with pytest.raises(InterferenceError) as info:
        lkm_pin.KnotManipulator(paper_knot, link_radius=26.0)
    assert isinstance(info.value, ValueError)
    assert info.value.largest_radius == pytest.approx(largest)
    assert "25" in str(info.value) and info.value.links[0] in str(info.value)
    lkm_pin.KnotManipulator(paper_knot, link_radius=24.9)  # fits


def test_tracking_stops_before_links_touch(paper_robot):
    """Driven towards a collision, tracking stops with the pair; nothing touched on the way."""
    path = np.linspace(0.0, 1.0, 101)[:, None] * TOWARD_COLLISION
    with pytest.raises(TrackingError) as info:
        paper_robot.track(path)
    stop = info.value
    assert stop.reason is StopReason.INTERFERENCE and stop.links == ("GH", "KL")
    assert stop.detail.startswith("links GH and KL would touch")
    assert "interference: links GH and KL would touch" in str(stop)
    r = paper_robot.link_radius
    last = stick_distances(paper_robot, stop.last_configuration)
    closest = min(last, key=last.get)
    assert {paper_robot.knot.link_name(k) for k in closest} == {"KL", "GH"}
    margin = DEFAULT_SETTINGS.clearance_margin * paper_robot.knot.scale
    assert 0.0 < last[closest] - 2 * r < 2 * margin  # stopped just before contact
    for q in stop.configurations[::10]:
        assert min(stick_distances(paper_robot, q).values()) > 2 * r


def test_interference_check_can_be_turned_off(paper_robot):
    """Without the check the same path goes further (to a singularity)."""
    path = np.linspace(0.0, 1.0, 101)[:, None] * TOWARD_COLLISION
    with pytest.raises(TrackingError) as info:
        paper_robot.track(path, check_interference=False)
    assert info.value.reason is StopReason.SINGULARITY and info.value.step > 40


def test_solve_reports_a_solution_outside_the_limits(paper_knot):
    """A closed configuration outside the limits is a ClosureError carrying it, not a result."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.05, 0.05)})
    a = [0.1, 0.0, -0.1, 0.05, 0.0, 0.1]  # closes with D = 0.1296 (test_closure)
    with pytest.raises(ClosureError, match=r"violates joint limits: D=0.129") as info:
        robot.solve_closure(a)
    assert info.value.configuration[3] == pytest.approx(0.12955575, abs=1e-6)
    unlimited = lkm_pin.KnotManipulator(paper_knot)
    np.testing.assert_allclose(info.value.configuration, unlimited.solve_closure(a), atol=1e-9)
    flagged = closure.solve(robot.loop, robot.actuation, a, check_limits=False)
    assert not flagged.within_limits and flagged.violations == ("D=0.129556 not in [-0.05, 0.05]",)
    np.testing.assert_allclose(flagged.q, info.value.configuration, atol=1e-9)


def test_assembly_modes_honour_limits(paper_knot):
    """The flipped mode at home (D = pi) is dropped by limits of +-2 rad, or flagged on request."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits=(-2.0, 2.0))
    valid = closure.assembly_modes(robot.loop, robot.actuation, np.zeros(6), starts=128)
    assert len(valid) == 1 and np.allclose(valid[0].q, 0.0)
    every = closure.assembly_modes(
        robot.loop, robot.actuation, np.zeros(6), starts=128, within_limits=False
    )
    assert len(every) == 2
    assert every[1].violations and not every[1].within_limits
    assert any(v.startswith("D=") for v in every[1].violations)


def test_tracking_stops_before_leaving_a_limit(paper_knot):
    """Tracking stops before a joint leaves its limits, at the limit."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.05, 0.05)})
    path = np.linspace(0.0, 1.0, 51)[:, None] * np.array([0.1, 0.0, -0.1, 0.05, 0.0, 0.1])
    with pytest.raises(TrackingError, match="joint limit: joint D would leave") as info:
        robot.track(path)
    assert info.value.reason is StopReason.JOINT_LIMIT
    assert info.value.detail.startswith("joint D would leave [-0.05, 0.05]")
    d = info.value.last_configuration[3]
    assert abs(d) <= 0.05 and abs(d) > 0.049
    assert np.all(np.abs(info.value.configurations[:, 3]) <= 0.05)


def test_start_outside_limits_or_touching_is_refused(paper_knot, paper_robot):
    """A q_start outside the limits, or with touching links, is refused by track."""
    robot = lkm_pin.KnotManipulator(paper_knot)
    modes = closure.assembly_modes(robot.loop, robot.actuation, np.zeros(6), starts=64)
    limited = lkm_pin.KnotManipulator(paper_knot, joint_limits=(-2.0, 2.0))
    with pytest.raises(lkm_pin.InputError, match="within the joint limits"):
        limited.track(np.zeros((3, 6)), q_start=modes[1].q)
    # Past the contact of GH and KL on the collision path (tracked without the check).
    path = np.linspace(0.0, 1.0, 101)[:, None] * TOWARD_COLLISION
    q = paper_robot.track(path[:64], check_interference=False)[-1]
    r = paper_robot.link_radius
    assert min(stick_distances(paper_robot, q).values()) < 2 * r - 1.0  # overlapping
    assert paper_robot.clearance(q).touching
    stay = np.tile(q[[0, 1, 2, 9, 10, 11]], (3, 1))
    with pytest.raises(lkm_pin.InputError, match="interference-free configuration"):
        paper_robot.track(stay, q_start=q)
    assert paper_robot.track(stay, q_start=q, check_interference=False).shape == (3, 12)

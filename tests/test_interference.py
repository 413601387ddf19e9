"""Link interference (coal capsules), knot preservation along tracking, joint limits."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin import engine as eng
from lkm_pin.analysis import closure, interference
from lkm_pin.engine import DEFAULT_SETTINGS
from lkm_pin.errors import ClosureError, InterferenceError, StopReason, TrackingError
from lkm_pin.knots import catalog
from reference import exp_screw, segment_distance, stick_distances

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


def test_a_stop_before_contact_can_be_left_but_not_passed(paper_robot):
    """From the furthest point before contact the way back is tracked, the way on is not."""
    path = np.linspace(0.0, 1.0, 101)[:, None] * TOWARD_COLLISION
    with pytest.raises(TrackingError) as info:
        paper_robot.track(path)
    q = np.asarray(info.value.last_configuration)
    r = paper_robot.link_radius
    margin = DEFAULT_SETTINGS.clearance_margin * paper_robot.knot.scale
    gap = min(stick_distances(paper_robot, q).values()) - 2 * r
    assert 0.0 < gap < margin  # within the margin, where every step used to be refused
    start = q[paper_robot.active_columns]
    back = paper_robot.track(paper_robot.line_path(np.zeros(6), rows=60, start=start), q)
    assert np.abs(back[-1]).max() < 1e-9  # home again: the same branch
    gaps = [min(stick_distances(paper_robot, row).values()) - 2 * r for row in back]
    assert min(gaps) == pytest.approx(gap, rel=1e-9) and gaps[1] > gap  # leaving at once
    onward = start + np.linspace(0.0, 0.05, 11)[:, None] * TOWARD_COLLISION
    with pytest.raises(TrackingError) as again:
        paper_robot.track(onward, q)
    assert again.value.reason is StopReason.INTERFERENCE and again.value.links == ("GH", "KL")
    stopped = np.asarray(again.value.last_configuration)
    assert 0.0 < min(stick_distances(paper_robot, stopped).values()) - 2 * r <= gap + 1e-12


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
    """A closed configuration outside the limits is a ClosureError carrying it, not a result.

    Newton's nearest solution (branch="any") is reported with the violation; the
    branch solve stops where the line of actives makes D reach its limit.
    """
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits={"D": (-0.05, 0.05)})
    a = [0.1, 0.0, -0.1, 0.05, 0.0, 0.1]  # closes with D = 0.1296 (test_closure)
    with pytest.raises(lkm_pin.BranchError, match=r"joint D would leave \[-0.05, 0.05\]") as stop:
        robot.solve_closure(a)
    assert stop.value.stop is StopReason.JOINT_LIMIT and 0.2 < stop.value.fraction < 0.8
    assert stop.value.configuration[3] == pytest.approx(0.05, abs=1e-4)
    with pytest.raises(ClosureError, match=r"violates joint limits: D=0.129") as info:
        robot.solve_closure(a, branch="any")
    assert info.value.configuration[3] == pytest.approx(0.12955575, abs=1e-6)
    unlimited = lkm_pin.KnotManipulator(paper_knot)
    np.testing.assert_allclose(info.value.configuration, unlimited.solve_closure(a), atol=1e-9)
    flagged = closure.solve(robot.loop, robot.actuation, a, check_limits=False)
    assert not flagged.within_limits and flagged.violations == ("D=0.129556 not in [-0.05, 0.05]",)
    np.testing.assert_allclose(flagged.q, info.value.configuration, atol=1e-9)


def test_assembly_modes_honour_limits(paper_knot):
    """The flipped mode at home (D = pi) is flagged outside limits of +-2 rad."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits=(-2.0, 2.0))
    every = robot.assembly_modes(np.zeros(6))
    valid = every.within_limits()
    assert len(valid) == 1 and np.allclose(valid[0].q, 0.0)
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
    modes = robot.assembly_modes(np.zeros(6))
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


# ---------------------------------------------------------------------- culling


@pytest.fixture(scope="module")
def grown_robot() -> lkm_pin.KnotManipulator:
    """The trefoil grown to 49 sticks (the catalogue's trefoil_48)."""
    return lkm_pin.KnotManipulator(catalog.get("trefoil_48"))


def stick_segments(robot, q):
    """Each link's stick (both ends) at any q, closed or not, by products of exponentials.

    A link moves with the joints between it and the fixed link on its branch of
    the tree: forward (joints fixed, ..., k - 1) up to the cut joint, backward
    (joints fixed - 1, ..., k, angles negated) for the rest, including the link
    after the cut, whose real copy (the one with the capsule) is on branch 2.
    """
    knot, n = robot.knot, robot.n
    fixed, cut = robot.fixed_link, robot.labels.index(robot.cut)
    home = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T]).T
    segments = {}
    for k in range(n):
        motion = pin.SE3.Identity()
        if (k - fixed) % n <= (cut - fixed) % n:
            joints, sign = [(fixed + t) % n for t in range((k - fixed) % n)], 1.0
        else:
            joints, sign = [(fixed - 1 - t) % n for t in range((fixed - 1 - k) % n + 1)], -1.0
        for i in joints:
            motion = motion * exp_screw(home[i], sign * q[i])
        segments[k] = (motion.act(knot.vertices[(k - 1) % n]), motion.act(knot.vertices[k]))
    return segments


def brute_force(robot, q, tie):
    """Smallest capsule distance over all non-adjacent pairs and the pairs within tie of it.

    Axis distances of the sticks of :func:`stick_segments` by a hand-written
    segment distance (tests/reference.py), minus 2 r, for every pair.
    """
    n, ends = robot.n, stick_segments(robot, q)
    capsule = {
        (i, j): segment_distance(*ends[i], *ends[j]) - 2 * robot.link_radius
        for i in range(n)
        for j in range(i + 2, n - 1 if i == 0 else n)
    }
    smallest = min(capsule.values())
    return smallest, sorted(p for p, d in capsule.items() if d <= smallest + tie), capsule


def random_configurations(robot, rng, count):
    """Closed configurations near home, then unclosed ones, small to large.

    The clearance takes any q; the largest make sticks cross (negative distances).
    """
    out = [np.zeros(robot.n)]
    while len(out) < count // 2:
        try:
            out.append(robot.solve_closure(rng.uniform(-0.1, 0.1, robot.n - 6)))
        except ClosureError:
            continue
    for amplitude in np.geomspace(0.01, 2.0, count - len(out)):
        out.append(rng.uniform(-amplitude, amplitude, robot.n))
    return out


@pytest.mark.parametrize("name", ["paper", "grown"])
def test_culled_clearance_equals_brute_force(paper_robot, grown_robot, rng, name):
    """The culled clearance is the brute-force minimum over all pairs.

    Its pair is the first in pair order within the tie tolerance; distances()
    lists every pair's distance in pair order.
    """
    robot = paper_robot if name == "paper" else grown_robot
    tie = DEFAULT_SETTINGS.tie_tolerance * robot.knot.scale
    crossing = 0
    for q in random_configurations(robot, rng, 24):
        smallest, tied, capsule = brute_force(robot, q, tie)
        c = robot.clearance(q)
        assert c.distance == pytest.approx(smallest, abs=1e-9)
        assert c.links == tied[0]
        crossing += smallest < 0
        distances = interference.compute_distances(robot.loop, robot.actuation, q)
        expected = [capsule[pair] for pair in robot.loop.pair_links]
        np.testing.assert_allclose(distances, expected, rtol=0, atol=1e-9)
    assert crossing >= 2  # overlapping capsules were among the cases


@pytest.mark.parametrize("name", ["paper", "grown"])
def test_culled_ties_within_a_wide_tolerance(paper_robot, grown_robot, rng, name):
    """With tie_tolerance 0.05 L many pairs are tied; the pair named is the first of them."""
    robot = paper_robot if name == "paper" else grown_robot
    settings = eng.Settings()
    settings.tie_tolerance = 0.05
    engine = eng.build_engine(robot.loop, robot.actuation, settings)
    sizes = []
    for q in random_configurations(robot, rng, 16):
        smallest, tied, _ = brute_force(robot, q, 0.05 * robot.knot.scale)
        c = engine.clearance(q)
        assert c.distance == pytest.approx(smallest, abs=1e-9)
        assert (c.link1, c.link2) == tied[0]
        assert c.pair == robot.loop.pair_links.index(tied[0])
        sizes.append(len(tied))
    assert max(sizes) > 3


def test_exact_ties_at_home_of_a_grown_knot(grown_robot):
    """At home the lattice makes many pairs exactly equidistant; the first in pair order wins."""
    smallest, tied, _ = brute_force(grown_robot, np.zeros(grown_robot.n), 1e-9)
    assert len(tied) > 1
    c = grown_robot.clearance()
    assert c.links == tied[0] and c.distance == pytest.approx(smallest, abs=1e-9)


def test_clearance_does_not_depend_on_the_previous_call(grown_robot, rng):
    """The search starts from the previous call's pair; the answer is that of a fresh engine."""
    used = eng.build_engine(grown_robot.loop, grown_robot.actuation)
    configurations = random_configurations(grown_robot, rng, 12)
    for q, p in zip(configurations, configurations[1:] + configurations[:1], strict=True):
        used.clearance(p)
        fresh = eng.build_engine(grown_robot.loop, grown_robot.actuation).clearance(q)
        again = used.clearance(q)
        assert (again.distance, again.link1, again.link2) == (
            fresh.distance,
            fresh.link1,
            fresh.link2,
        )


def test_pair_order_is_made_on_demand(grown_robot):
    """No collision pairs in the geometry; pair_links (i < j, non-adjacent, ascending) on demand."""
    loop = lkm_pin.KnotManipulator(catalog.get("trefoil_48")).loop
    assert len(loop.geometry.collisionPairs) == 0
    assert "pair_links" not in loop.__dict__  # not built with the model
    n = loop.n
    expected = [(i, j) for i in range(n) for j in range(i + 1, n) if (j - i) % n not in (1, n - 1)]
    assert list(loop.pair_links) == expected and len(expected) == n * (n - 3) // 2
    assert sorted(loop.capsule_links) == list(range(n))


def test_largest_radius_of_a_grown_knot(grown_robot):
    """The home check (culled, in Python) finds the closest axes: half their distance fits."""
    knot = grown_robot.knot
    axes = stick_distances(grown_robot, np.zeros(knot.n))
    closest = min(axes.values())
    with pytest.raises(InterferenceError) as info:
        lkm_pin.KnotManipulator(knot, link_radius=0.6 * closest)
    assert info.value.largest_radius == pytest.approx(closest / 2, abs=1e-9)
    first = min(pair for pair, d in axes.items() if d <= closest + 1e-9)
    assert info.value.links == tuple(knot.link_name(k) for k in first)
    lkm_pin.KnotManipulator(knot, link_radius=0.49 * closest)  # fits


def test_engine_needs_one_capsule_per_link(paper_robot):
    """The engine refuses capsule links that do not name each link once."""
    loop = paper_robot.loop
    for links in ([0] * 12, list(range(11)), [*range(11), 12]):
        with pytest.raises(ValueError, match="capsule"):
            eng.Engine(
                loop.model,
                loop.weld,
                loop.geometry,
                list(loop.joint_ids),
                links,
                loop.end_effector_frame,
                loop.scale,
                loop.limits,
                list(paper_robot.actuation.active),
                DEFAULT_SETTINGS,
            )


#: Builds a 204-stick manipulator in a fresh process and reports what it holds
#: and how much its peak resident set grew (VmHWM reset just before the build).
LARGE_KNOT = textwrap.dedent(
    """
    import json
    from pathlib import Path

    import lkm_pin
    from lkm_pin.knots import catalog


    def kib(field):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])


    knot = catalog.torus_knot(2, 49)
    Path("/proc/self/clear_refs").write_text("5")
    before = kib("VmRSS")
    robot = lkm_pin.KnotManipulator(knot)
    peak = kib("VmHWM") - before
    c = robot.clearance()
    loop = robot.loop
    print(json.dumps({
        "n": knot.n,
        "pairs": len(loop.geometry.collisionPairs),
        "pair_links_built": "pair_links" in loop.__dict__,
        "peak_kib": peak,
        "clearance": [c.distance, list(c.links)],
    }))
    """
)


def test_a_large_knot_builds_without_per_pair_data():
    """204 sticks (20298 pairs): no collision pairs, no pair list, peak growth well under 150 MiB.

    Per-pair collision data (about 5 KiB a pair) and Pinocchio data with their
    nv^3 second-order tensors (about 260 MiB at this size) would each exceed it.
    """
    out = subprocess.run(
        [sys.executable, "-c", LARGE_KNOT], capture_output=True, text=True, check=True
    )
    report = json.loads(out.stdout)
    assert report["n"] == 204
    assert report["pairs"] == 0 and not report["pair_links_built"]
    assert 0 < report["peak_kib"] < 150 * 1024
    robot = lkm_pin.KnotManipulator(catalog.torus_knot(2, 49))
    smallest, tied, _ = brute_force(robot, np.zeros(robot.n), 1e-9)
    assert report["clearance"][0] == pytest.approx(smallest, abs=1e-9)
    assert tuple(report["clearance"][1]) == tied[0]

"""Assembly modes by elimination, checked against an independent multi-start search.

The elimination (lkm_pin.analysis.modes) claims every real closed
configuration for given actives. The checks here do not use it to judge
itself: closure is verified with the screw-product reference of the tests
(products of exponentials of the screws from the vertices), and completeness
against Newton solves from many spread starts, a search that knows nothing of
the elimination.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis import closure
from lkm_pin.analysis.modes import MODE_DISTINCTION, ModeSet, assembly_modes, path_modes
from lkm_pin.knots import catalog
from oracle import multistart_modes
from reference import poe_reference

#: Closure of a mode by the reference product of exponentials (normalised error).
CLOSED = 1e-10


def _closed(knot, q) -> float:
    return float(np.linalg.norm(poe_reference(knot, q, 5)[0]))


@pytest.fixture(scope="module")
def sample(paper_robot_module):
    """200 seeded inputs within +-0.5 rad and their mode sets."""
    rng = np.random.default_rng(2024)
    actives = rng.uniform(-0.5, 0.5, (200, 6))
    return actives, [paper_robot_module.assembly_modes(a) for a in actives]


@pytest.fixture(scope="module")
def paper_robot_module():
    return lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")


def test_home_has_two_modes_of_sixteen(paper_knot, paper_robot):
    """At home: 2 real modes of 16 complex solutions, home and the flipped one, certified."""
    modes = paper_robot.assembly_modes(np.zeros(6))
    assert isinstance(modes, ModeSet) and modes.complete and modes.problem is None
    assert modes.complex_count == 16 and len(modes) == 2 and modes.merged == 0
    np.testing.assert_allclose(modes[0].q, 0.0, atol=1e-12)
    flipped = modes[1].q[3:9]  # D..I
    np.testing.assert_allclose(
        np.abs(flipped), [np.pi, 2.2142974355881813, np.pi, np.pi, 2.2142974355881813, np.pi]
    )
    for mode in modes:
        assert mode.error_norm < 1e-10 and _closed(paper_knot, mode.q) < CLOSED
        assert mode.within_limits and mode.clearance.distance > 0
        s = paper_robot.singularity(mode.q).jp_singular_values
        assert mode.sigma == pytest.approx(s[-1] / s[0], rel=1e-9)


def test_every_mode_closes_and_is_distinct(paper_knot, sample):
    """Every mode of the sample closes (reference screws) to 1e-10 and no two coincide."""
    actives, sets = sample
    for a, modes in zip(actives, sets, strict=True):
        assert modes.complete, modes.problem
        assert modes.complex_count == 16
        for i, mode in enumerate(modes):
            np.testing.assert_array_equal(mode.q[[0, 1, 2, 9, 10, 11]], a)
            assert mode.error_norm < 1e-10
            assert _closed(paper_knot, mode.q) < CLOSED
            for other in modes.modes[i + 1 :]:
                assert np.abs(closure.wrap_angles(mode.q - other.q)).max() > MODE_DISTINCTION


def test_the_search_never_finds_a_mode_the_elimination_lacks(paper_robot_module, sample):
    """On 200 seeded inputs, Newton from 257 spread starts finds no mode missing from the set."""
    actives, sets = sample
    found_total = 0
    for t, (a, modes) in enumerate(zip(actives, sets, strict=True)):
        found = multistart_modes(paper_robot_module, a, starts=256, seed=t)
        found_total += len(found)
        for q in found:
            assert modes.index_of(q, 1e-6) is not None, (t, a, q)
    assert found_total > 400  # the search did find modes: at least 2 per input on average


def test_real_counts_are_even_and_vary(sample):
    """Real solutions of a real degree-16 system come in an even number; 0 to 6 occur here."""
    _, sets = sample
    counts = Counter(len(m) for m in sets)
    assert all(k % 2 == 0 for k in counts)
    assert counts[2] > 0 and counts[4] > 0  # the count changes with the input


def test_modes_are_the_configurations_tracking_reaches(paper_robot):
    """The modes at the end of a tracked line include the configuration tracking reaches."""
    target = np.array([0.2, -0.1, 0.15, 0.05, -0.2, 0.1])
    Q = paper_robot.track(paper_robot.line_path(target, rows=60), check_interference=False)
    modes = paper_robot.assembly_modes(target)
    assert modes.index_of(Q[-1], 1e-8) is not None


def test_unreachable_actives_have_no_mode():
    """Where no closed configuration exists the set is empty and still certified."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    modes = robot.assembly_modes(np.full(6, np.pi / 2))
    assert len(modes) == 0 and modes.complete and modes.complex_count == 16
    assert modes.configurations.shape == (0, 12)


def test_limits_are_flagged_not_dropped(paper_knot):
    """Modes outside the joint limits are returned, flagged, with the violations named."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits=(-2.0, 2.0))
    modes = robot.assembly_modes(np.zeros(6))
    assert len(modes) == 2 and [m.within_limits for m in modes] == [True, False]
    assert any(v.startswith("D=") for v in modes[1].violations)


@pytest.mark.parametrize("name", ["trefoil_mirror", "trefoil_grid", "torus_2_5", "trefoil_48"])
def test_other_knots_are_complete_away_from_home(name):
    """Other knots' passive chains: certified at random actives, and the search agrees."""
    robot = lkm_pin.KnotManipulator(catalog.get(name))
    rng = np.random.default_rng(7)
    for t in range(3):
        a = rng.uniform(-0.3, 0.3, robot.n - 6)
        modes = robot.assembly_modes(a)
        assert modes.complete, (name, modes.problem)
        for mode in modes:
            assert robot.closure_error_norm(mode.q) < 1e-9
        for q in multistart_modes(robot, a, starts=48, seed=t):
            assert modes.index_of(q, 1e-6) is not None


def test_a_degenerate_chain_is_reported_not_counted():
    """Where the elimination's checks fail the set says so and is not called complete."""
    robot = lkm_pin.KnotManipulator(catalog.get("unknot"))
    modes = robot.assembly_modes(np.zeros(robot.n - 6))
    assert not modes.complete and modes.problem


def test_path_labels_are_stable_and_meetings_reported(paper_knot, paper_robot):
    """Towards a singularity the path keeps label 1 and nears a mode born on the way."""
    path = np.linspace(0.0, 1.0, 201)[:, None] * np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])
    with pytest.raises(lkm_pin.TrackingError) as stop:
        paper_robot.track(path, check_interference=False)
    assert stop.value.reason is lkm_pin.StopReason.SINGULARITY
    Q = stop.value.configurations
    labels = paper_robot.path_modes(Q)
    assert set(labels.labels) == {1} and labels.complete and len(labels.counts) == len(Q)
    for t in range(len(Q)):
        assert labels.mode_sets[t].index_of(Q[t]) is not None
        assert len(set(labels.mode_labels[t])) == len(labels.mode_labels[t])
    assert labels.counts[0] == 2 and labels.counts[-1] == 4  # two modes are born on the way
    assert set(labels.mode_labels[0]) == {1, 2} and set(labels.mode_labels[-1]) == {1, 2, 3, 4}
    # Where the tracker stopped (J_p nearly singular), another mode is close and
    # closing in: the path passes near where the two meet.
    last = labels.meetings[-1]
    assert last == len(Q) - 1 and labels.nearest[last] < 0.25
    assert labels.nearest[last] < 0.5 * labels.nearest[len(Q) // 2]
    s = paper_robot.singularity(Q[last]).jp_singular_values
    assert s[-1] / s[0] < 0.01
    k = labels.mode_labels[last].index(labels.nearest_labels[last])
    other = labels.mode_sets[last][k].q
    assert _closed(paper_knot, other) < CLOSED
    assert np.abs(closure.wrap_angles(other - Q[last])).max() == pytest.approx(labels.nearest[last])


def test_path_modes_refuse_open_configurations(paper_robot):
    """Rows that are not closed configurations are refused in one line."""
    Q = np.zeros((2, 12))
    Q[1, 3] = 0.3
    with pytest.raises(lkm_pin.InputError, match="closed configurations"):
        path_modes(paper_robot.loop, paper_robot.actuation, Q)


def test_assembly_modes_function_matches_the_facade(paper_robot):
    a = [0.1, 0.0, -0.1, 0.05, 0.0, 0.1]
    x = assembly_modes(paper_robot.loop, paper_robot.actuation, a)
    y = paper_robot.assembly_modes(a)
    np.testing.assert_allclose(x.configurations, y.configurations, atol=0)

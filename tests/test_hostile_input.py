"""Careless and hostile input to the library: the package's own errors, one line each.

Also the counts of admissible active sets for knots too large to enumerate,
checked against an exhaustive enumeration where one is feasible.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest

import lkm_pin
from lkm_pin import InputError, KnotGeometryError, LatticeKnot
from lkm_pin.analysis import velocity, workspace
from lkm_pin.knots import catalog
from lkm_pin.paper import paper_manipulator


@pytest.fixture(scope="module")
def robot():
    return paper_manipulator()


def _one_line(error: BaseException) -> str:
    text = str(error)
    assert "\n" not in text, text
    return text


@pytest.mark.parametrize(
    ("build", "words"),
    [
        (lambda: LatticeKnot.from_vertices(np.zeros((0, 3))), "at least 4 sticks, got 0"),
        (lambda: LatticeKnot.from_vertices(np.zeros((2, 3))), "at least 4 sticks, got 2"),
        (lambda: LatticeKnot.from_grid([], []), "permutations of 0..n-1 (n >= 2)"),
        (lambda: LatticeKnot.from_grid([0, "a"], [1, 0]), "permutations of 0..n-1"),
        (lambda: LatticeKnot.from_grid([0, 1], [1]), "permutations of 0..n-1"),
        (lambda: LatticeKnot.from_vertices("abc"), "array of real numbers"),
        (lambda: LatticeKnot.from_vertices([[None, 1, 2]] * 5), "NoneType values"),
    ],
)
def test_empty_or_malformed_polygons_are_knot_geometry_errors(build, words):
    with pytest.raises(KnotGeometryError) as caught:
        build()
    assert words in _one_line(caught.value)


def test_complex_vertices_are_refused_not_truncated(robot):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's ComplexWarning would be an error here
        for build in (
            lambda: LatticeKnot.from_vertices(robot.knot.vertices + 1j),
            lambda: LatticeKnot(robot.knot.vertices.astype(complex)),
        ):
            with pytest.raises(KnotGeometryError) as caught:
                build()
            assert "complex128" in _one_line(caught.value)


@pytest.mark.parametrize(
    "name", [5, None, b"trefoil", "a\x00b", "line\nbreak", "tab\there", "\x1b[31m"]
)
def test_knot_names_must_be_printable_strings(robot, name):
    with pytest.raises(KnotGeometryError, match="name must be a string of printable characters"):
        LatticeKnot.from_vertices(robot.knot.vertices, name=name)


@pytest.mark.parametrize("bad", ["\x07", "A\x00", "B\r", "\x1b"])
def test_labels_with_control_characters_are_refused(robot, bad):
    labels = [bad, *"BCDEFGHIJKL"]
    with pytest.raises(KnotGeometryError, match="control characters"):
        LatticeKnot.from_vertices(robot.knot.vertices, labels=labels)


def test_printable_unicode_names_and_labels_round_trip_through_the_urdf(robot):
    """What is accepted can be written and read back."""
    labels = ["Ä", "B", "C", "D", "E", "F", "G", "H", "I", "J", "K", "Ω"]
    knot = LatticeKnot.from_vertices(robot.knot.vertices, labels=labels, name="trèfle à 12")
    built = lkm_pin.KnotManipulator(knot)
    back = lkm_pin.KnotManipulator.from_urdf(built.to_urdf())
    assert back.knot.name == "trèfle à 12" and back.labels == tuple(labels)


@pytest.mark.parametrize("flag", ["no", "yes", 0, 1, None, 2.0])
def test_track_flags_are_booleans(robot, flag):
    with pytest.raises(InputError, match="check_interference"):
        robot.track(robot.demo_path(5), check_interference=flag)


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"seed": -1}, "invalid seed: got -1"),
        ({"seed": 1.5}, "invalid seed: got 1.5"),
        ({"seed": "0"}, "invalid seed"),
        ({"active_range": 1e9}, "half-widths in (0, pi]"),
        ({"active_range": -0.1}, "half-widths in (0, pi]"),
        ({"active_range": float("nan")}, "half-widths in (0, pi]"),
        ({"n": 0}, "invalid n: got 0"),
        ({"executor": "pool"}, "concurrent.futures.Executor"),
    ],
)
def test_workspace_arguments_are_checked_before_any_work(robot, options, words):
    arguments = {"n": 5, "active_range": 0.1, **options}
    with pytest.raises(InputError) as caught:
        workspace.sample(robot.loop, robot.actuation, **arguments)
    assert words in _one_line(caught.value)


def test_grow_gives_the_sticks_asked_for():
    """One stick short, a corner move (one stick) is preferred to a bump (two)."""
    for sticks in (13, 27, 48, 61):
        assert catalog.grow(lkm_pin.trefoil(), sticks, seed=sticks).n == sticks
    assert catalog.get("trefoil_48").n == 48


def test_every_catalogue_knot_describes_itself_truthfully():
    """`lkm knots` shows what the knot is: the sticks its description names."""
    for name in catalog.names():
        knot = catalog.get(name)
        words = catalog.description(name).split()
        for before, after in itertools.pairwise(words):
            if after == "sticks" and before.isdigit():
                assert int(before) == knot.n, (name, catalog.description(name))


def _rank_deficient_count_by_enumeration(robot):
    """Every candidate tested, whatever the count: the exact reference."""
    jacobian = velocity.compute_loop_jacobian(robot.loop, robot.actuation)
    return len(velocity.admissible_sets_of_jacobian(robot.loop, jacobian, limit=10**9))


def test_a_rank_deficient_knot_counts_zero_without_enumerating_and_enumeration_agrees():
    robot = lkm_pin.KnotManipulator(catalog.get("trefoil_grid"))
    count = robot.count_admissible_active_sets()
    assert count.exact and count.count == 0 and count.candidates == math.comb(20, 6)
    assert "rank 3 < 6" in count.method
    assert _rank_deficient_count_by_enumeration(robot) == 0


def test_the_estimate_brackets_the_exact_count(monkeypatch):
    """Forced to estimate on a knot it can enumerate, the interval holds the exact count."""
    robot = lkm_pin.KnotManipulator(catalog.get("figure_eight"))
    exact = robot.count_admissible_active_sets()
    admissible = set(robot.admissible_active_sets())
    assert exact.exact and exact.count == len(admissible)
    monkeypatch.setattr(velocity, "MAX_ACTIVE_SET_CANDIDATES", 100)
    estimate = robot.count_admissible_active_sets(samples=4000, seed=3)
    assert not estimate.exact and estimate.drawn == 4000
    assert estimate.low <= exact.count <= estimate.high
    assert estimate.high - estimate.low < 0.1 * exact.candidates
    assert estimate.examples and set(estimate.examples) <= admissible


def test_a_large_knot_is_estimated_in_one_line():
    robot = lkm_pin.KnotManipulator(catalog.get("trefoil_48"))
    count = robot.count_admissible_active_sets()
    assert not count.exact and count.candidates == math.comb(48, 6)
    assert 0 < count.low <= count.count <= count.high < count.candidates
    text = _one_line(count)
    assert text.startswith(f"about {count.count} of the {count.candidates} candidates")
    assert "estimated from 20000 sets drawn uniformly (seed 0)" in text
    with pytest.raises(InputError, match="at most 200000 candidate active sets"):
        robot.admissible_active_sets()

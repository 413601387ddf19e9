"""Knot identification: the catalogue, rotations, reversal, mirrors, and invalid input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lkm_pin
from lkm_pin.errors import KnotGeometryError
from lkm_pin.knots import catalog
from lkm_pin.knots.knot_type import KNOT_TABLE, identify, planar_diagram
from reference import paper_jacobian, poe_reference


@pytest.mark.parametrize("name", catalog.names())
def test_catalogue_entries_are_what_they_claim(name):
    """Each entry is identified as its recorded type, with a consistent determinant."""
    knot = catalog.get(name)
    kind = knot.knot_type()
    assert kind.name == catalog.expected_type(name)
    alexander = KNOT_TABLE[kind.name][0]
    assert kind.alexander in (alexander, tuple(-x for x in alexander))
    assert kind.determinant == abs(sum(c * (-1) ** k for k, c in enumerate(alexander)))
    assert kind.total_turning_angle == pytest.approx(knot.n * math.pi / 2)
    if kind.name != "0_1":  # Fary-Milnor: a non-trivial knot turns by more than 4 pi
        assert kind.fary_milnor


def test_trefoil_handedness_and_mirror():
    """The paper's trefoil is left-handed; its mirror is right-handed; 4_1 has no handedness."""
    assert catalog.get("trefoil").knot_type().chirality == "left"
    assert catalog.get("trefoil_mirror").knot_type().chirality == "right"
    assert catalog.get("figure_eight").knot_type().chirality is None
    assert catalog.get("trefoil").mirrored().knot_type().chirality == "right"


def _rotation_matrices():
    """The 24 rotations of the cubic lattice."""
    out = []
    for perm in [(0, 1, 2), (1, 2, 0), (2, 0, 1), (1, 0, 2), (0, 2, 1), (2, 1, 0)]:
        for signs in [
            (1, 1, 1),
            (1, -1, -1),
            (-1, 1, -1),
            (-1, -1, 1),
            (-1, -1, -1),
            (1, 1, -1),
            (1, -1, 1),
            (-1, 1, 1),
        ]:
            m = np.zeros((3, 3))
            for row, (col, sign) in enumerate(zip(perm, signs, strict=True)):
                m[row, col] = sign
            if np.isclose(np.linalg.det(m), 1.0):
                out.append(m)
    return out


@pytest.mark.parametrize("name", ["trefoil", "figure_eight", "torus_2_5"])
def test_identification_is_invariant_under_lattice_rotations_and_reversal(name):
    """Rotating the knot by a lattice symmetry, or reversing it, keeps type and handedness."""
    knot = catalog.get(name)
    reference = knot.knot_type()
    rotations = _rotation_matrices()
    assert len(rotations) == 24
    for m in rotations[::5]:
        turned = lkm_pin.LatticeKnot.from_vertices(knot.vertices @ m.T)
        kind = turned.knot_type(seed=3)
        assert (kind.name, kind.chirality) == (reference.name, reference.chirality)
    back = knot.reversed().knot_type(seed=5)
    assert (back.name, back.chirality) == (reference.name, reference.chirality)


def test_projections_are_checked_for_genericity():
    """Projecting along a lattice axis is refused (sticks overlap), a random one is accepted."""
    from lkm_pin.knots.knot_type import ProjectionError

    with pytest.raises(ProjectionError):
        planar_diagram(catalog.get("trefoil"), np.eye(3))
    pd, writhe = planar_diagram(
        catalog.get("trefoil"),
        _rotation_matrices()[0]
        @ np.array([[0.6, -0.8, 0.0], [0.48, 0.36, -0.8], [0.64, 0.48, 0.6]]),
    )
    assert len(pd) >= 3 and abs(writhe) <= len(pd)


@pytest.mark.parametrize(
    ("directions", "lengths", "match"),
    [
        ("+x +y -x", 1, "at least 4 sticks|do not close"),
        ("+x +y -x -z", 1, "do not close"),
        ("+x +q -x -y", 1, "unknown direction '\\+q'"),
        ("+x +y -x -y", [1, 1, 1], "4 directions but 3 lengths"),
        ("+x +x +y -x -x -y", 1, "collinear.*merge"),
    ],
)
def test_from_directions_rejects_bad_input(directions, lengths, match):
    """Each malformed description is a KnotGeometryError saying what is wrong."""
    with pytest.raises(KnotGeometryError, match=match):
        lkm_pin.LatticeKnot.from_directions(directions, lengths)


def test_from_directions_builds_the_papers_trefoil():
    """The trefoil's sticks written as directions and lengths give its vertices back."""
    knot = lkm_pin.trefoil()
    tokens = []
    for stick in knot.sticks:
        axis = int(np.argmax(np.abs(stick)))
        tokens.append(("+" if stick[axis] > 0 else "-") + "xyz"[axis])
    rebuilt = lkm_pin.LatticeKnot.from_directions(" ".join(tokens), knot.lengths)
    np.testing.assert_allclose(rebuilt.vertices, knot.vertices)


def test_grid_diagrams_that_are_links_are_rejected():
    """A grid diagram of a two-component link is refused."""
    with pytest.raises(KnotGeometryError, match="is a link"):
        lkm_pin.LatticeKnot.from_grid([0, 1, 2, 3], [1, 0, 3, 2])
    with pytest.raises(KnotGeometryError, match="permutations"):
        lkm_pin.LatticeKnot.from_grid([0, 1, 2], [0, 2, 1])


def test_a_manipulator_needs_seven_sticks():
    """A 4-stick square is a valid lattice polygon but not a movable manipulator."""
    square = lkm_pin.LatticeKnot.from_vertices([(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)])
    with pytest.raises(lkm_pin.InputError, match="at least 7 sticks"):
        lkm_pin.KnotManipulator(square)


def test_figure_eight_manipulator_has_mobility_eight():
    """N = 14: Grubler-Kutzbach 8, and the loop Jacobian has rank 6 at home."""
    robot = lkm_pin.KnotManipulator(catalog.get("figure_eight"))
    assert robot.mobility() == (8, 8)
    theta = robot.joint_rates(np.ones(8))
    assert np.linalg.norm(robot.loop_jacobian() @ theta) < 1e-9 * 100


@pytest.mark.parametrize("sticks", [13, 30, 60])
def test_grown_knots_keep_their_type(sticks):
    """Growth by corner moves keeps the trefoil a trefoil."""
    grown = catalog.grow(lkm_pin.trefoil(), sticks, seed=sticks)
    assert grown.n == sticks
    assert grown.knot_type().name == "3_1"


def _screws(knot, q, cut):
    return poe_reference(knot, q, cut)[1]


@st.composite
def lattice_knots(draw):
    base = draw(st.sampled_from(["trefoil", "trefoil_mirror", "figure_eight"]))
    sticks = draw(st.integers(min_value=0, max_value=10))
    seed = draw(st.integers(min_value=0, max_value=10_000))
    knot = catalog.get(base)
    return catalog.grow(knot, knot.n + sticks, seed=seed) if sticks else knot


@settings(max_examples=25, deadline=None)
@given(knot=lattice_knots(), seed=st.integers(min_value=0, max_value=10_000))
def test_property_constraint_jacobian_is_the_screws_and_rates_close(knot, seed):
    """For random valid lattice knots: J matches screws from the vertices, J @ rates = 0."""
    robot = lkm_pin.KnotManipulator(knot)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1, 1, knot.n)
    cut = robot.labels.index(robot.cut)
    np.testing.assert_allclose(
        robot.loop_jacobian(q, check_closed=False), _screws(knot, q, cut), atol=1e-9 * knot.scale
    )
    home = np.vstack([knot.home_axes.T, np.cross(knot.vertices, knot.home_axes).T])
    np.testing.assert_allclose(robot.loop_jacobian(), home, atol=1e-9 * knot.scale)
    if robot.singularity().jp_singular:
        return
    theta = robot.joint_rates(rng.normal(size=knot.n - 6))
    assert np.linalg.norm(robot.loop_jacobian() @ theta) <= 1e-9 * knot.scale * max(
        1.0, float(np.abs(theta).max())
    )


def test_paper_jacobian_still_matches_for_the_catalogue_trefoil():
    """The catalogue's trefoil is the paper's: its Jacobian is Eq. 7."""
    robot = lkm_pin.KnotManipulator(catalog.get("trefoil"))
    np.testing.assert_allclose(robot.loop_jacobian(), paper_jacobian(150, 100, 50), atol=1e-9)


def test_identify_on_the_unknot_and_table_names():
    """The unknot has trivial invariants; every table polynomial is symmetric, Delta(1) = 1."""
    kind = identify(catalog.get("unknot"))
    assert (kind.name, kind.alexander, kind.determinant, kind.genus) == ("0_1", (1,), 1, 0)
    for poly, _, _ in KNOT_TABLE.values():
        assert sum(poly) == 1 and poly == poly[::-1]

"""Lattice geometry: the paper's trefoil, its closure condition, polygon validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lkm_pin
from lkm_pin.errors import ClosureConditionError, KnotGeometryError
from reference import CLOSING_DIMENSIONS, paper_axes, paper_moments


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_trefoil_vertices_reproduce_eq5_moments(dims):
    """Each trefoil vertex r gives the paper's line moment r x s of Eq. 5."""
    knot = lkm_pin.trefoil(*dims)
    moments = np.cross(knot.vertices, paper_axes())
    np.testing.assert_allclose(moments, paper_moments(*dims), atol=1e-12 * max(dims))


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_trefoil_home_axes_are_eq4(dims):
    """The normal-of-two-sticks rule gives the axes of Eq. 4."""
    np.testing.assert_array_equal(lkm_pin.trefoil(*dims).home_axes, paper_axes())


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_trefoil_link_lengths_match_paper_assignment(dims):
    """Links GH, CD, KL have length a; AB, EF, IJ c; the other six b."""
    a, b, c = dims
    knot = lkm_pin.trefoil(*dims)
    expected = {
        "GH": a,
        "CD": a,
        "KL": a,
        "AB": c,
        "EF": c,
        "IJ": c,
        "LA": b,
        "BC": b,
        "DE": b,
        "FG": b,
        "HI": b,
        "JK": b,
    }
    got = {knot.link_name(k): knot.link_lengths[k] for k in range(12)}
    assert got.keys() == expected.keys()
    for name, length in expected.items():
        assert got[name] == pytest.approx(length, rel=1e-12), name


def _perpendicular_feet(a: float, b: float, c: float) -> float:
    """Largest gap between the two common-perpendicular feet on any joint axis of Eq. 4-5.

    Each joint axis is the line through s x m with direction s. A lattice polygon
    whose sticks join consecutive axes exists exactly when, on every axis, the
    foot of the perpendicular from the previous axis meets the foot from the next.
    """
    s, m = paper_axes(), paper_moments(a, b, c)
    points = np.cross(s, m)  # closest point of each line to O (|s| = 1)

    def foot(i: int, j: int) -> np.ndarray:
        # Point of line i closest to line j (non-parallel lines).
        d = points[j] - points[i]
        n = np.cross(s[i], s[j])
        t = np.dot(np.cross(d, s[j]), n) / np.dot(n, n)
        return points[i] + t * s[i]

    gaps = [np.linalg.norm(foot(i, (i - 1) % 12) - foot(i, (i + 1) % 12)) for i in range(12)]
    return float(max(gaps))


@pytest.mark.parametrize("dims", CLOSING_DIMENSIONS)
def test_eq5_axes_form_a_polygon_when_condition_holds(dims):
    """From Eq. 5 alone: the axes bound a lattice polygon when a + c = 2 b."""
    assert _perpendicular_feet(*dims) < 1e-12 * max(dims)


@pytest.mark.parametrize("dims", [(150.0, 100.0, 60.0), (1.0, 1.0, 0.5), (3.0, 1.0, 1.0)])
def test_eq5_axes_do_not_close_otherwise(dims):
    """From Eq. 5 alone: with a + c != 2 b some axis has two distinct feet (no polygon)."""
    assert _perpendicular_feet(*dims) > 1e-3 * max(dims)


@pytest.mark.parametrize("dims", [(150.0, 100.0, 60.0), (1.0, 1.0, 0.5), (100.0, 100.0, 50.0)])
def test_trefoil_rejects_non_closing_lengths(dims):
    """A + c != 2 b is a ClosureConditionError naming the condition and the values."""
    with pytest.raises(ClosureConditionError) as info:
        lkm_pin.trefoil(*dims)
    message = str(info.value)
    assert "a + c = 2 b" in message
    for value in dims:
        assert f"{value:g}" in message
    assert isinstance(info.value, ValueError)
    assert info.value.values == dict(zip("abc", dims, strict=True))


@pytest.mark.parametrize(
    ("dims", "name"),
    [
        ((0.0, 100.0, 50.0), "a"),
        ((150.0, -1.0, 50.0), "b"),
        ((150.0, 100.0, math.nan), "c"),
        ((math.inf, 100.0, 50.0), "a"),
        (("150", 100.0, 50.0), "a"),
    ],
)
def test_trefoil_rejects_bad_lengths(dims, name):
    """Non-positive, non-finite or non-numeric lengths are rejected, naming the length."""
    with pytest.raises(ClosureConditionError, match=f"length {name} must be"):
        lkm_pin.trefoil(*dims)


def test_trefoil_rejects_equal_lengths():
    """A = b = c closes but puts joint G on joint A: rejected as not embedded."""
    with pytest.raises(ClosureConditionError, match="joint G falls on joint A"):
        lkm_pin.trefoil(1.0, 1.0, 1.0)


def test_total_turning_angle_is_six_pi(paper_knot):
    """Twelve right-angle turns: 6 pi, above the Fary-Milnor bound 4 pi (Section 2)."""
    assert paper_knot.total_turning_angle == pytest.approx(6 * math.pi, rel=1e-15)


def test_vertices_are_read_only(paper_knot):
    """A frozen knot's vertex array cannot be modified in place."""
    with pytest.raises(ValueError):
        paper_knot.vertices[0, 0] = 1.0


SQUARE_PLUS = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)]


@pytest.mark.parametrize(
    ("points", "match"),
    [
        ([(0, 0, 0), (1, 0, 0), (1, 1, 0)], "at least 4 sticks"),
        (
            [(0, 0, 0), (2, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)],
            r"stick 1 \(B->C\) has zero length",
        ),
        ([(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 1)], r"stick 2 \(C->D\) .* not along a lattice"),
        ([(0, 0, 0), (1, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)], "collinear.*merge"),
        ([(0, 0, 0), (2, 0, 0), (2, 2, 0), (1, 2, 0), (1, -1, 0), (0, -1, 0)], "touch or cross"),
    ],
)
def test_invalid_polygons_are_rejected(points, match):
    """Each kind of invalid lattice polygon gets a KnotGeometryError naming the place."""
    with pytest.raises(KnotGeometryError, match=match):
        lkm_pin.LatticeKnot.from_vertices(points)


def test_from_vertices_translates_and_scales():
    """from_vertices puts the first point at the origin and multiplies by scale."""
    knot = lkm_pin.LatticeKnot.from_vertices(np.array(SQUARE_PLUS) + 5, scale=2.0)
    np.testing.assert_array_equal(knot.vertices, np.array(SQUARE_PLUS) * 2.0)
    assert knot.labels == ("A", "B", "C", "D")

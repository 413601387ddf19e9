"""Named lattice knots, each with its source or construction.

Every entry's knot type is checked by the test suite with
:func:`lkm_pin.knots.knot_type.identify` (generic projections and knot Floer homology).

* ``trefoil``: the paper's 12-stick trefoil, a, b, c = 150, 100, 50
  (:func:`lkm_pin.trefoil`). s_L(3_1) = 12 (Huh and Oh, J. Knot Theory
  Ramifications 14, 2005). It is the left-handed trefoil.
* ``trefoil_mirror``: its mirror image (x -> -x), the right-handed trefoil.
* ``figure_eight``: a 14-stick 4_1, s_L(4_1) = 14 (Huh and Oh 2005); vertices
  from public lattice-knot visualisation data (unit steps, length 34), here
  scaled by 25 so that its sticks are 25 to 100 long like the trefoil's.
* ``unknot``: the 8-stick lattice polygon of the 2 x 2 grid diagram.
* ``trefoil_grid``, ``torus_2_5``, ``torus_3_4``: torus knots T(2, 3) = 3_1,
  T(2, 5) = 5_1 and T(3, 4) = 8_19 from their grid diagrams
  (:meth:`LatticeKnot.from_grid` with X in column r and O in column r + p of
  row r, grid number p + q), 20, 28 and 28 sticks, scaled by 25. Their joint
  axes all lie in the xy plane, so their loop Jacobians have rank 3 at home:
  they are knots, but no choice of actuation moves them from home.
* ``trefoil_48``: the paper's trefoil grown to 48 sticks by :func:`grow`
  (seed 0), a full-rank manipulator of mobility 42.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .lattice import LatticeKnot, trefoil

#: Scale [length per lattice step] of the grid-built and figure-eight entries.
GRID_SCALE = 25.0

FIGURE_EIGHT_POINTS = (
    (0, 0, 0),
    (1, 0, 0),
    (1, 2, 0),
    (1, 2, 2),
    (1, -1, 2),
    (-1, -1, 2),
    (-1, 3, 2),
    (2, 3, 2),
    (2, 3, 1),
    (2, 1, 1),
    (0, 1, 1),
    (0, 4, 1),
    (0, 4, 3),
    (0, 0, 3),
)


def torus_knot(p: int, q: int, scale: float = GRID_SCALE) -> LatticeKnot:
    """The torus knot T(p, q) (gcd 1) from its (p + q) x (p + q) grid diagram: 4 (p + q) sticks."""
    if p < 1 or q < 1 or np.gcd(p, q) != 1:
        raise InputError("p, q", (p, q), "positive coprime integers")
    n = p + q
    return LatticeKnot.from_grid(
        list(range(n)), [(i + p) % n for i in range(n)], scale, name=f"torus_{p}_{q}"
    )


def _renamed(knot: LatticeKnot, name: str) -> LatticeKnot:
    return LatticeKnot(knot.vertices, knot.labels, name)


CATALOG: dict[str, tuple[Callable[[], LatticeKnot], str, str]] = {
    "trefoil": (trefoil, "3_1", "the paper's trefoil, a, b, c = 150, 100, 50"),
    "trefoil_mirror": (
        lambda: _renamed(trefoil().mirrored(), "trefoil_mirror"),
        "3_1",
        "mirror image of the paper's trefoil",
    ),
    "figure_eight": (
        lambda: LatticeKnot.from_vertices(FIGURE_EIGHT_POINTS, GRID_SCALE, name="figure_eight"),
        "4_1",
        "14-stick figure-eight (s_L = 14), lattice-knot data",
    ),
    "unknot": (
        lambda: LatticeKnot.from_grid([0, 1], [1, 0], GRID_SCALE, name="unknot"),
        "0_1",
        "8-stick unknot from the 2 x 2 grid diagram",
    ),
    "trefoil_grid": (lambda: torus_knot(2, 3), "3_1", "T(2,3) from its grid diagram"),
    "torus_2_5": (lambda: torus_knot(2, 5), "5_1", "T(2,5) from its grid diagram"),
    "torus_3_4": (lambda: torus_knot(3, 4), "8_19", "T(3,4) from its grid diagram"),
    "trefoil_48": (
        lambda: _renamed(grow(trefoil(), 48), "trefoil_48"),
        "3_1",
        "the paper's trefoil grown to 48 sticks by corner moves",
    ),
}


def names() -> list[str]:
    """Names of the catalogue's knots."""
    return list(CATALOG)


def get(name: str) -> LatticeKnot:
    """The catalogue's knot of this name."""
    try:
        factory = CATALOG[name][0]
    except KeyError:
        raise InputError("knot", name, f"one of {', '.join(CATALOG)}") from None
    return factory()


def expected_type(name: str) -> str:
    """The knot type the catalogue records for an entry (checked by the tests)."""
    return CATALOG[name][1]


def description(name: str) -> str:
    """The entry's source or construction in a few words."""
    return CATALOG[name][2]


def grow(knot: LatticeKnot, sticks: int, step: float | None = None, seed: int = 0) -> LatticeKnot:
    """A lattice knot of the same type with more sticks, by repeated corner moves.

    A move takes a stick V_i -> V_i+1. If its neighbours run along two different
    axes it replaces V_i -> V_i+1 -> V_i+2 by V_i -> V_i + e -> V_i+1 + e -> V_i+2,
    e a short step against the next stick's direction (one stick more);
    otherwise it lifts the stick along the third axis, V_i -> V_i + e ->
    V_i+1 + e -> V_i+1 (two sticks more). Consecutive sticks stay
    perpendicular. A move that would make two sticks touch is skipped, so the
    polygon stays embedded; the swept band between a stick and its shifted
    copy is a thin rectangle that no other stick crosses when the move is
    short (the validation rejects any move that touches), so the knot type is
    kept, and the tests check it. Sticks are tried in a seeded random order.
    One stick short of the count, only corner moves are tried first, so the
    result has exactly ``sticks`` sticks unless no corner move fits then
    (``sticks + 1``).

    Args:
        knot: The starting knot.
        sticks: Number of sticks wanted.
        step: Length of e (default a fifth of the shortest stick).
        seed: Seed of the order in which sticks are tried.
    """
    rng = np.random.default_rng(seed)
    vertices = [np.array(v, dtype=float) for v in knot.vertices]
    size = float(knot.lengths.min()) / 5.0 if step is None else float(step)
    while len(vertices) < sticks:
        # One stick to go: a corner move (one stick) if any fits, else a bump (two).
        passes = (False, True) if len(vertices) == sticks - 1 else (True,)
        order = rng.permutation(len(vertices))
        for bumps in passes:
            candidate = _first_move(vertices, order, size, rng, bumps)
            if candidate is not None:
                break
        if candidate is None:
            raise InputError("sticks", sticks, f"at most {len(vertices)} (no move fits)")
        vertices = candidate
    points = np.array(vertices)
    return LatticeKnot(points - points[0] + 0.0, name=f"{knot.name}_{sticks}" if knot.name else "")


def _first_move(
    vertices: list[NDArray[np.float64]],
    order: NDArray[np.int64],
    size: float,
    rng: np.random.Generator,
    bumps: bool,
) -> list[NDArray[np.float64]] | None:
    """The vertices after the first move that fits, trying sticks in ``order`` (see grow)."""
    from ..errors import KnotGeometryError

    n = len(vertices)
    for i in order:
        if i + 2 > n - 1:
            continue  # keep vertex A first and fixed
        a, b, c = vertices[i], vertices[i + 1], vertices[(i + 2) % n]
        before_axis = int(np.argmax(np.abs(a - vertices[i - 1])))
        after = c - b
        after_axis = int(np.argmax(np.abs(after)))
        if before_axis != after_axis:
            # Corner move: shift the stick against the next one (one stick more).
            e = -size * after / np.abs(after).max()
            candidate = [*vertices[: i + 1], a + e, b + e, *vertices[i + 2 :]]
        elif bumps:
            # Bump: lift the stick along the third axis (two sticks more).
            axis_of_stick = int(np.argmax(np.abs(b - a)))
            third = 3 - before_axis - axis_of_stick
            e = size * (1.0 if rng.random() < 0.5 else -1.0) * np.eye(3)[third]
            candidate = [*vertices[: i + 1], a + e, b + e, *vertices[i + 1 :]]
        else:
            continue
        try:
            LatticeKnot(np.array(candidate) - candidate[0])
        except KnotGeometryError:
            continue
        return candidate
    return None

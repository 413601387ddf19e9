"""Which knot a lattice polygon is: generic projection -> planar diagram code -> invariants.

Lattice polygons are the worst case for a knot diagram: projected along a
lattice axis, sticks overlap and vertices fall on sticks. :func:`planar_diagram`
therefore projects along a random direction (a seeded random rotation),
checks that the projection is generic (every crossing is a transverse
crossing of two stick interiors, well away from any vertex, and no two
crossings share a stick parameter), and writes the crossings as a PD code in
the KnotTheory convention: each crossing X[i, j, k, l] lists its four edges
counter-clockwise, starting from the incoming under-strand.

The invariants come from a maintained library: spherogram's knot Floer
homology (no Sage needed), whose graded Euler characteristic is the
Alexander polynomial,

.. math:: \\Delta_K(t) = \\sum_{m, a} (-1)^m \\operatorname{rank} \\widehat{HFK}_m(K, a) \\, t^a,

together with the Seifert genus, fiberedness and tau. :func:`identify` repeats
this for several random rotations and requires them to agree.

Chirality: tau > 0 is reported "right" (the right-handed trefoil has tau = 1),
tau < 0 "left", tau = 0 None (amphichiral, like 4_1, or undetermined by tau).

Needs the ``knots`` extra: ``pip install lkm-pin[knots]`` (spherogram).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import LKMError

if TYPE_CHECKING:  # identify takes a LatticeKnot, which calls it back in knot_type()
    from .lattice import LatticeKnot

#: Crossings closer than this (fraction of a stick) to a stick end, or two
#: crossings closer than this along one stick, make a projection non-generic.
GENERIC_MARGIN = 1e-6
#: Random rotations compared by :func:`identify`.
PROJECTIONS = 3

#: Alexander polynomials (symmetric coefficients, lowest degree first), Seifert genus
#: and fiberedness of the prime knots named by :func:`identify` (up to 7 crossings,
#: and the torus knot T(3, 4) = 8_19), as spherogram computes them for its Rolfsen
#: table entries. A match names the knot only among these: with more crossings
#: other knots share invariants (6_1 and 9_46 share all three).
KNOT_TABLE: dict[str, tuple[tuple[int, ...], int, bool]] = {
    "0_1": ((1,), 0, True),
    "3_1": ((1, -1, 1), 1, True),
    "4_1": ((-1, 3, -1), 1, True),
    "5_1": ((1, -1, 1, -1, 1), 2, True),
    "5_2": ((2, -3, 2), 1, False),
    "6_1": ((-2, 5, -2), 1, False),
    "6_2": ((-1, 3, -3, 3, -1), 2, True),
    "6_3": ((1, -3, 5, -3, 1), 2, True),
    "7_1": ((1, -1, 1, -1, 1, -1, 1), 3, True),
    "7_2": ((3, -5, 3), 1, False),
    "7_3": ((2, -3, 3, -3, 2), 2, False),
    "7_4": ((4, -7, 4), 1, False),
    "7_5": ((2, -4, 5, -4, 2), 2, False),
    "7_6": ((-1, 5, -7, 5, -1), 2, True),
    "7_7": ((1, -5, 9, -5, 1), 2, True),
    "8_19": ((1, -1, 0, 1, 0, -1, 1), 3, True),
}


@dataclass(frozen=True)
class KnotType:
    """Invariants of a lattice knot.

    Attributes:
        alexander: Coefficients of the normalised Alexander polynomial
            (symmetric, Delta(1) = 1), lowest degree first.
        determinant: |Delta(-1)|.
        genus: Seifert genus.
        fibered: Whether the knot is fibered.
        tau: Ozsvath-Szabo tau invariant.
        writhe: Writhe (sum of crossing signs) of the projection used.
        crossings: Crossings of that projection.
        name: Rolfsen name when the invariants match exactly one knot of
            :data:`KNOT_TABLE` ("0_1", "3_1", ...), else None.
        chirality: "right", "left" or None (see the module docstring).
        total_turning_angle: Sum of the exterior angles [rad].
    """

    alexander: tuple[int, ...]
    determinant: int
    genus: int
    fibered: bool
    tau: int
    writhe: int
    crossings: int
    name: str | None
    chirality: str | None
    total_turning_angle: float

    @property
    def fary_milnor(self) -> bool:
        """Whether the total turning angle exceeds 4 pi, which any non-trivial knot needs."""
        return self.total_turning_angle > 4.0 * math.pi

    def __str__(self) -> str:
        name = self.name or "unnamed"
        hand = f", {self.chirality}-handed" if self.chirality else ""
        return (
            f"{name}{hand}: Alexander {list(self.alexander)}, determinant {self.determinant}, "
            f"genus {self.genus}, tau {self.tau}; projection with {self.crossings} crossings, "
            f"writhe {self.writhe}; total turning {self.total_turning_angle / math.pi:g} pi"
        )


class ProjectionError(LKMError):
    """A projection is not generic (retry with another rotation)."""


def _random_rotation(rng: np.random.Generator) -> NDArray[np.float64]:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return np.asarray(q)


def planar_diagram(knot: LatticeKnot, rotation: NDArray[np.float64]) -> tuple[list[list[int]], int]:
    """PD code and writhe of the knot projected to the xy plane after a rotation.

    Raises:
        ProjectionError: If the projection is not generic.
    """
    points = knot.vertices @ rotation.T
    n = knot.n
    start, end = points, np.roll(points, -1, axis=0)
    passages: list[tuple[float, int, bool]] = []  # (loop parameter, crossing id, over?)
    crossing_data: list[tuple[NDArray[np.float64], NDArray[np.float64]]] = []
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue
            d1 = end[i, :2] - start[i, :2]
            d2 = end[j, :2] - start[j, :2]
            det = d1[0] * -d2[1] - d1[1] * -d2[0]
            scale = float(np.linalg.norm(d1) * np.linalg.norm(d2))
            if abs(det) <= GENERIC_MARGIN * scale:
                gap = start[j, :2] - start[i, :2]
                if abs(d1[0] * gap[1] - d1[1] * gap[0]) <= GENERIC_MARGIN * scale:
                    # On one line in projection: a problem only if the pieces overlap.
                    dd = float(d1 @ d1)
                    u0 = float(gap @ d1) / dd
                    u1 = float((end[j, :2] - start[i, :2]) @ d1) / dd
                    if max(u0, u1) > -GENERIC_MARGIN and min(u0, u1) < 1 + GENERIC_MARGIN:
                        raise ProjectionError(f"sticks {i} and {j} overlap in projection")
                continue
            rhs = start[j, :2] - start[i, :2]
            s = (rhs[0] * -d2[1] - rhs[1] * -d2[0]) / det
            t = (d1[0] * rhs[1] - d1[1] * rhs[0]) / det
            inside = (-GENERIC_MARGIN < s < 1 + GENERIC_MARGIN) and (
                -GENERIC_MARGIN < t < 1 + GENERIC_MARGIN
            )
            if not inside:
                continue
            if min(s, 1 - s, t, 1 - t) < GENERIC_MARGIN:
                raise ProjectionError(f"a crossing of sticks {i} and {j} is at a vertex")
            zi = start[i, 2] + s * (end[i, 2] - start[i, 2])
            zj = start[j, 2] + t * (end[j, 2] - start[j, 2])
            if abs(zi - zj) <= GENERIC_MARGIN * knot.scale:
                raise ProjectionError(f"sticks {i} and {j} meet")
            over_i = bool(zi > zj)
            c = len(crossing_data)
            direction_i, direction_j = d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)
            over, under = (direction_i, direction_j) if over_i else (direction_j, direction_i)
            crossing_data.append((over, under))
            passages.append((i + s, c, over_i))
            passages.append((j + t, c, not over_i))
    if not passages:
        return [], 0
    passages.sort()
    params = np.array([p for p, _, _ in passages])
    if np.min(np.diff(np.append(params, params[0] + n))) < GENERIC_MARGIN:
        raise ProjectionError("two crossings at the same point of a stick")
    m = len(passages)
    incoming: dict[tuple[int, bool], int] = {}
    outgoing: dict[tuple[int, bool], int] = {}
    for k, (_, crossing, is_over) in enumerate(passages):
        incoming[(crossing, is_over)] = (k - 1) % m + 1  # edge k-1 -> k, labels 1..m
        outgoing[(crossing, is_over)] = k + 1
    pd, writhe = [], 0
    for c, (d_over, d_under) in enumerate(crossing_data):
        sign = 1 if d_over[0] * d_under[1] - d_over[1] * d_under[0] > 0 else -1
        writhe += sign
        i_, k_ = incoming[(c, False)], outgoing[(c, False)]
        over_in, over_out = incoming[(c, True)], outgoing[(c, True)]
        pd.append([i_, over_out, k_, over_in] if sign > 0 else [i_, over_in, k_, over_out])
    return pd, writhe


def _invariants(pd: list[list[int]]) -> tuple[tuple[int, ...], int, bool, int]:
    try:
        import spherogram
    except ImportError as exc:
        raise LKMError("knot identification needs spherogram: pip install lkm-pin[knots]") from exc
    if not pd:
        return (1,), 0, True, 0
    link = spherogram.Link(pd)
    if len(link.link_components) != 1:
        raise LKMError(f"the diagram has {len(link.link_components)} components, not one")
    link.simplify("global")
    if len(link.crossings) == 0:
        return (1,), 0, True, 0
    hfk = link.knot_floer_homology()
    coefficients: dict[int, int] = {}
    for (alexander, maslov), rank in hfk["ranks"].items():
        sign = 1 if maslov % 2 == 0 else -1
        coefficients[alexander] = coefficients.get(alexander, 0) + sign * int(rank)
    low, high = min(coefficients), max(coefficients)
    poly = tuple(coefficients.get(a, 0) for a in range(low, high + 1))
    return poly, int(hfk["seifert_genus"]), bool(hfk["fibered"]), int(hfk["tau"])


def _name(poly: tuple[int, ...], genus: int, fibered: bool) -> str | None:
    matches = [
        name
        for name, (p, g, f) in KNOT_TABLE.items()
        if (p == poly or p == tuple(-x for x in poly)) and g == genus and f == fibered
    ]
    return matches[0] if len(matches) == 1 else None


def identify(knot: LatticeKnot, seed: int = 0, projections: int = PROJECTIONS) -> KnotType:
    """The knot type of a lattice polygon, agreed by several generic projections.

    Raises:
        LKMError: If the projections disagree (which would be a bug), or if no
            generic projection is found in 100 tries.
    """
    rng = np.random.default_rng(seed)
    results: list[tuple[tuple[tuple[int, ...], int, bool, int], int, int]] = []
    tries = 0
    while len(results) < projections:
        tries += 1
        if tries > 100:
            raise LKMError("no generic projection found in 100 random rotations")
        try:
            pd, writhe = planar_diagram(knot, _random_rotation(rng))
        except ProjectionError:
            continue
        results.append((_invariants(pd), writhe, len(pd)))
    invariants = {r[0] for r in results}
    if len(invariants) != 1:
        raise LKMError(f"projections disagree on the invariants: {sorted(invariants)}")
    (poly, genus, fibered, tau), writhe, crossings = results[0]
    if sum(poly) < 0:
        poly = tuple(-x for x in poly)
    chirality = "right" if tau > 0 else "left" if tau < 0 else None
    return KnotType(
        alexander=poly,
        determinant=abs(sum(c * (-1) ** k for k, c in enumerate(poly))),
        genus=genus,
        fibered=fibered,
        tau=tau,
        writhe=writhe,
        crossings=crossings,
        name=_name(poly, genus, fibered),
        chirality=chirality,
        total_turning_angle=knot.total_turning_angle,
    )

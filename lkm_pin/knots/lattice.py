"""Lattice polygons: the geometry of a lattice knot, before any joint or link.

A lattice knot with n sticks is a closed polygon with vertices
:math:`V_0, \\dots, V_{n-1}` whose sticks :math:`V_i \\to V_{i+1}` (indices mod n)
run along the coordinate axes. Read as a mechanism, vertex i is revolute joint i
(labelled A, B, C, ...) and stick i is link i + 1, so that link k runs from
joint k - 1 to joint k and link 0 is the stick from the last joint back to A.

The home axis of joint i is the normal of its two sticks,

.. math::

    s_i = \\pm \\frac{d_{i-1} \\times d_i}{\\lVert d_{i-1} \\times d_i \\rVert},
    \\qquad d_i = V_{i+1} - V_i,

with the sign chosen so that s_i points along the positive direction of its
lattice axis. For the paper's trefoil this gives Eq. 4 (z, x, y, z, x, y, ...).

Units: lengths are the user's units (the paper's "units"); angles in radians.
"""

from __future__ import annotations

import math
import string
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ClosureConditionError, KnotGeometryError

if TYPE_CHECKING:
    from .knot_type import KnotType

#: Relative tolerance (times the longest stick) for "on a lattice axis",
#: "zero length" and "touching".
GEOMETRY_TOLERANCE = 1e-9

#: Fewest sticks of a lattice polygon with a joint axis at every vertex.
MIN_STICKS = 4

#: Range of coordinate magnitudes accepted: far enough from under- and overflow
#: that products of lengths (inertias, moments) stay finite and exact enough.
MIN_SIZE = 1e-6
MAX_SIZE = 1e9

_AXIS_NAMES = ("x", "y", "z")


def default_labels(n: int) -> tuple[str, ...]:
    """Joint labels A, B, ..., Z, then A1, ..., Z1, A2, ... for n joints.

    >>> default_labels(12)
    ('A', 'B', 'C', 'D', 'E', 'F', 'G', 'H', 'I', 'J', 'K', 'L')
    """
    letters = string.ascii_uppercase
    return tuple(letters[i % 26] + (str(i // 26) if i >= 26 else "") for i in range(n))


def _kind(array: NDArray[np.generic]) -> str:
    """What an array that is not real numbers holds, in a few words."""
    if array.dtype == object:
        return f"{type(array.item(0) if array.size else None).__name__} values"
    return f"values of type {array.dtype}, shape {array.shape}"


@dataclass(frozen=True, eq=False)
class LatticeKnot:
    """A closed lattice polygon read as a chain of revolute joints.

    Attributes:
        vertices: (n, 3) joint positions in loop order, joint A at the origin,
            the fixed frame's axes along the lattice [length].
        labels: One label per joint, in loop order (default A, B, C, ...).
        name: Free-form name ("trefoil").

    Raises:
        KnotGeometryError: If the polygon has fewer than 4 sticks, a stick off
            the lattice directions or of zero length, two consecutive collinear
            sticks (no joint axis at their common vertex), or two non-adjacent
            sticks that touch or cross.
    """

    vertices: NDArray[np.float64]
    labels: tuple[str, ...] = field(default=())
    name: str = ""

    def __post_init__(self) -> None:
        try:
            raw = np.asarray(self.vertices)
        except (TypeError, ValueError):
            raw = np.asarray(None)
        if raw.dtype.kind not in "iuf":
            raise KnotGeometryError(
                f"vertices must be an (n, 3) array of real numbers, got {_kind(raw)}",
                values=self.vertices,
            )
        vertices = np.array(raw, dtype=float)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise KnotGeometryError(
                f"vertices must be an (n, 3) array of points, got shape {vertices.shape}",
                values=vertices.shape,
            )
        n = vertices.shape[0]
        if n < MIN_STICKS:
            raise KnotGeometryError(
                f"a lattice polygon needs at least {MIN_STICKS} sticks, got {n}", values=n
            )
        if not np.all(np.isfinite(vertices)):
            bad = int(np.argwhere(~np.isfinite(vertices))[0, 0])
            raise KnotGeometryError(
                f"vertex {bad} is not finite: {vertices[bad].tolist()}",
                where=f"vertex {bad}",
                values=vertices[bad].tolist(),
            )
        labels = tuple(self.labels) if len(self.labels) else default_labels(n)
        if (
            len(labels) != n
            or len(set(labels)) != n
            or not all(
                isinstance(x, str)
                and x
                and x.isprintable()
                and not any(c.isspace() or c == "," for c in x)
                for x in labels
            )
        ):
            raise KnotGeometryError(
                f"labels must be {n} distinct non-empty strings without spaces, commas or "
                f"control characters, got {labels!r}",
                values=labels,
            )
        if not isinstance(self.name, str) or not self.name.isprintable():
            raise KnotGeometryError(
                f"name must be a string of printable characters, got {self.name!r}",
                values=self.name,
            )
        if np.any(vertices[0] != 0.0):
            raise KnotGeometryError(
                f"joint {labels[0]} must be at the origin (the fixed frame is attached "
                f"there), got {vertices[0].tolist()}; use LatticeKnot.from_vertices to "
                "translate",
                where=f"vertex 0 ({labels[0]})",
                values=vertices[0].tolist(),
            )
        vertices.setflags(write=False)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "labels", labels)
        _validate_polygon(vertices, labels)

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_vertices(
        cls,
        points: ArrayLike,
        scale: float = 1.0,
        labels: Sequence[str] = (),
        name: str = "",
    ) -> LatticeKnot:
        """Build a knot from lattice points in loop order, translated so the first is at 0.

        Args:
            points: (n, 3) points, joint A first; the closing stick back to A is implied.
            scale: Length of one lattice step [length].
            labels: Joint labels (default A, B, C, ...).
            name: Free-form name.
        """
        if not (_is_real(scale) and math.isfinite(scale) and scale > 0):
            raise KnotGeometryError(
                f"scale must be a positive finite length, got {scale!r}", values=scale
            )
        try:
            raw = np.asarray(points)
        except (TypeError, ValueError):
            raw = np.asarray(None)
        if raw.dtype.kind not in "iuf":
            raise KnotGeometryError(
                f"points must be an (n, 3) array of real numbers, got {_kind(raw)}", values=points
            )
        pts = np.array(raw, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise KnotGeometryError(
                f"points must be an (n, 3) array, got shape {pts.shape}", values=pts.shape
            )
        if len(pts) < MIN_STICKS:
            raise KnotGeometryError(
                f"a lattice polygon needs at least {MIN_STICKS} sticks, got {len(pts)} points",
                values=len(pts),
            )
        return cls(vertices=(pts - pts[0]) * scale + 0.0, labels=tuple(labels), name=name)

    @classmethod
    def from_directions(
        cls,
        directions: str | Sequence[str],
        lengths: float | Sequence[float],
        labels: Sequence[str] = (),
        name: str = "",
    ) -> LatticeKnot:
        """Build a knot from one signed lattice axis per stick, starting at the origin.

        Args:
            directions: "+y -z +x ..." (or a sequence of such tokens), one per
                stick in loop order; stick i runs from joint i to joint i + 1.
            lengths: One length for every stick, or one per stick [length].
            labels: Joint labels (default A, B, C, ...).
            name: Free-form name.

        Raises:
            KnotGeometryError: For an unknown direction token, a length count that
                does not match, or sticks that do not return to the origin; and
                everything the constructor checks.
        """
        tokens = directions.split() if isinstance(directions, str) else list(directions)
        unit = {
            f"{sign}{axis}": (1.0 if sign == "+" else -1.0) * np.eye(3)[k]
            for k, axis in enumerate(_AXIS_NAMES)
            for sign in "+-"
        }
        steps = []
        for i, token in enumerate(tokens):
            if token not in unit:
                raise KnotGeometryError(
                    f"stick {i}: unknown direction {token!r}; use one of {sorted(unit)}",
                    where=f"stick {i}",
                    values=token,
                )
            steps.append(unit[token])
        sizes = (
            np.broadcast_to(np.asarray(lengths, dtype=float), (len(steps),))
            if np.ndim(lengths) == 0
            else np.asarray(lengths, dtype=float)
        )
        if sizes.shape != (len(steps),):
            raise KnotGeometryError(
                f"{len(steps)} directions but {sizes.size} lengths", values=np.shape(lengths)
            )
        sticks = np.array(steps).reshape(-1, 3) * sizes[:, None]
        gap = sticks.sum(axis=0)
        if len(sticks) and np.abs(gap).max() > GEOMETRY_TOLERANCE * max(float(sizes.max()), 1.0):
            raise KnotGeometryError(
                f"the sticks do not close: they end at {gap.tolist()}, not back at the origin",
                where="closure",
                values=gap.tolist(),
            )
        vertices = (
            np.vstack([np.zeros(3), np.cumsum(sticks, axis=0)[:-1]])
            if len(sticks)
            else (np.zeros((0, 3)))
        )
        return cls(vertices=vertices + 0.0, labels=tuple(labels), name=name)

    @classmethod
    def from_grid(
        cls, xs: Sequence[int], os: Sequence[int], scale: float = 1.0, name: str = ""
    ) -> LatticeKnot:
        """The lattice knot of a grid diagram: 4 sticks per row of the grid.

        Row r of an n x n grid holds an X in column xs[r] and an O in column
        os[r] (each a permutation, xs[r] != os[r]). In the plane, every row
        joins its O to its X horizontally and every column its X to its O
        vertically, vertical lines crossing over horizontal ones. In the
        lattice the horizontal sticks lie at z = 0, the vertical ones at
        z = 1, joined by unit sticks along z at every X and O.

        Raises:
            KnotGeometryError: If xs, os are not such permutations or the
                diagram has more than one component.
        """
        n = len(xs)
        whole = all(
            isinstance(x, (int, np.integer)) and not isinstance(x, bool) for x in (*xs, *os)
        )
        if (
            n < 2
            or not whole
            or len(os) != n
            or sorted(xs) != list(range(n))
            or sorted(os) != list(range(n))
            or any(x == o for x, o in zip(xs, os, strict=True))
        ):
            raise KnotGeometryError(
                f"xs and os must be permutations of 0..n-1 (n >= 2) with xs[r] != os[r], got "
                f"{list(xs)} and {list(os)}",
                values=(list(xs), list(os)),
            )
        row_of_o = {o: r for r, o in enumerate(os)}
        points: list[tuple[float, float, float]] = []
        row, visited = 0, 0
        while True:
            # Start at the O of this row, go along the row to its X, up, along the column.
            o_col, x_col = os[row], xs[row]
            points += [(o_col, row, 0), (x_col, row, 0), (x_col, row, 1)]
            # The column x_col holds the O of the row whose os equals x_col.
            next_row = row_of_o[x_col]
            points.append((x_col, next_row, 1))
            visited += 1
            row = next_row
            if row == 0:
                break
        if visited != n:
            raise KnotGeometryError(
                f"the grid diagram is a link: the component through row 0 visits {visited} of "
                f"{n} rows",
                values=(list(xs), list(os)),
            )
        return cls.from_vertices(points, scale=scale, name=name)

    # ------------------------------------------------------------------ derived geometry

    @property
    def n(self) -> int:
        """Number of sticks (= joints = links)."""
        return int(self.vertices.shape[0])

    @cached_property
    def sticks(self) -> NDArray[np.float64]:
        """(n, 3) stick vectors d_i = V_{i+1} - V_i; stick i is link i + 1 [length]."""
        return _read_only(np.roll(self.vertices, -1, axis=0) - self.vertices)

    @cached_property
    def lengths(self) -> NDArray[np.float64]:
        """(n,) stick lengths; lengths[i] is the length of link i + 1 [length]."""
        # A stick runs along one axis: its length is its largest |component|.
        return _read_only(np.abs(self.sticks).max(axis=1))

    @property
    def link_lengths(self) -> NDArray[np.float64]:
        """(n,) link lengths in link order: link k runs from joint k - 1 to joint k."""
        return np.roll(self.lengths, 1)

    @cached_property
    def scale(self) -> float:
        """Longest stick, the length used to make tolerances unit-free [length]."""
        return float(self.lengths.max())

    @cached_property
    def home_axes(self) -> NDArray[np.float64]:
        """(n, 3) unit joint axes at home, each along the positive lattice direction.

        The normal of two perpendicular lattice sticks is the third lattice
        axis, the one neither stick runs along.
        """
        along = np.abs(self.sticks).argmax(axis=1)
        third = 3 - along - np.roll(along, 1)
        return _read_only(np.eye(3)[third])

    @property
    def turning_angles(self) -> NDArray[np.float64]:
        """(n,) exterior angle at each vertex [rad]; pi/2 everywhere on the lattice.

        Consecutive sticks of a valid lattice knot are perpendicular (collinear
        ones are rejected), so every exterior angle is exactly pi / 2.
        """
        return np.full(self.n, math.pi / 2.0)

    @property
    def total_turning_angle(self) -> float:
        """Sum of the exterior angles [rad] (Fary-Milnor: a non-trivial knot needs > 4 pi)."""
        return float(self.turning_angles.sum())

    def knot_type(self, seed: int = 0) -> KnotType:
        """Invariants and name of this knot; see :func:`lkm_pin.knots.knot_type.identify`.

        Needs the ``knots`` extra (spherogram).
        """
        from .knot_type import identify

        return identify(self, seed)

    def reversed(self) -> LatticeKnot:
        """The same polygon traversed backwards (A kept first): same knot type."""
        return LatticeKnot.from_vertices(np.roll(self.vertices[::-1], 1, axis=0), name=self.name)

    def mirrored(self) -> LatticeKnot:
        """The mirror image x -> -x: swaps the handedness of a chiral knot."""
        return LatticeKnot.from_vertices(self.vertices * np.array([-1.0, 1.0, 1.0]), name=self.name)

    def index(self, label: str) -> int:
        """Loop index of the joint with this label."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise KnotGeometryError(
                f"no joint labelled {label!r}; valid labels are {''.join(self.labels)}"
                if all(len(x) == 1 for x in self.labels)
                else f"no joint labelled {label!r}; valid labels are {list(self.labels)}",
                values=label,
            ) from None

    def link_name(self, k: int) -> str:
        """Name of link k by its end joints, e.g. link 0 of the trefoil is "LA"."""
        return self.labels[(k - 1) % self.n] + self.labels[k % self.n]

    def __repr__(self) -> str:
        return f"LatticeKnot(name={self.name!r}, n={self.n}, labels={''.join(self.labels)!r})"


def _is_real(value: object) -> bool:
    """A real number that is not a bool."""
    return isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(
        value, (bool, np.bool_)
    )


def _read_only(array: NDArray[np.float64]) -> NDArray[np.float64]:
    array.setflags(write=False)
    return array


def _axis_of(vector: NDArray[np.float64], tol: float) -> int | None:
    """Index of the lattice axis a vector lies along, or None if it is off-lattice."""
    big = np.abs(vector) > tol
    return int(np.argmax(big)) if int(big.sum()) == 1 else None


def _validate_polygon(vertices: NDArray[np.float64], labels: tuple[str, ...]) -> None:
    n = len(vertices)
    sticks = np.roll(vertices, -1, axis=0) - vertices
    lengths = np.abs(sticks).max(axis=1)
    size = float(np.abs(vertices).max())
    if not (MIN_SIZE <= size <= MAX_SIZE) or not np.isfinite(sticks).all():
        raise KnotGeometryError(
            f"the polygon's coordinates reach {size:.3g}; lkm-pin works with knots whose "
            f"coordinates are between {MIN_SIZE:g} and {MAX_SIZE:g} in magnitude (choose "
            "another unit of length)",
            values=size,
        )
    tol = GEOMETRY_TOLERANCE * float(lengths.max())

    def stick(i: int) -> str:
        return f"stick {i} ({labels[i]}->{labels[(i + 1) % n]})"

    axes: list[int] = []
    for i in range(n):
        if lengths[i] <= tol:
            raise KnotGeometryError(
                f"{stick(i)} has zero length: joints {labels[i]} and {labels[(i + 1) % n]} "
                f"coincide at {vertices[i].tolist()}; remove the repeated vertex",
                where=stick(i),
                values=vertices[i].tolist(),
            )
        axis = _axis_of(sticks[i], tol)
        if axis is None:
            raise KnotGeometryError(
                f"{stick(i)} = {sticks[i].tolist()} is not along a lattice direction "
                "(exactly one of x, y, z must change along a stick)",
                where=stick(i),
                values=sticks[i].tolist(),
            )
        axes.append(axis)
    for i in range(n):
        if axes[i - 1] == axes[i]:
            raise KnotGeometryError(
                f"{stick(i - 1 if i else n - 1)} and {stick(i)} are collinear (both along "
                f"{_AXIS_NAMES[axes[i]]}): joint {labels[i]} has no axis there; merge the "
                f"two sticks by removing vertex {labels[i]}",
                where=f"vertex {i} ({labels[i]})",
                values=vertices[i].tolist(),
            )
    # Two axis-aligned segments equal their bounding boxes, so they share a
    # point exactly when the boxes overlap on every axis.
    # Stick i against every later non-adjacent stick at once (the first pair found,
    # in (i, j) order, is the one reported).
    lo = np.minimum(vertices, np.roll(vertices, -1, axis=0))
    hi = np.maximum(vertices, np.roll(vertices, -1, axis=0))
    for i in range(n - 2):
        last = n - 1 if i == 0 else n  # sticks 0 and n - 1 are adjacent
        later = slice(i + 2, last)
        touching = np.all(
            np.maximum(lo[i], lo[later]) <= np.minimum(hi[i], hi[later]) + tol, axis=1
        )
        if touching.any():
            j = i + 2 + int(np.argmax(touching))
            raise KnotGeometryError(
                f"{stick(i)} and {stick(j)} touch or cross: the polygon is not an "
                "embedding (non-adjacent sticks must stay apart)",
                where=f"{stick(i)} and {stick(j)}",
                values=(vertices[i].tolist(), vertices[j].tolist()),
            )


TREFOIL_CONDITION = "a + c = 2 b"


def trefoil(a: float = 150.0, b: float = 100.0, c: float = 50.0) -> LatticeKnot:
    """The paper's 12-stick trefoil with link lengths a, b, c (Fig. 2).

    Links GH, CD, KL have length a; AB, EF, IJ have length c; LA, BC, DE, FG,
    HI, JK have length b. The vertices follow from the joint axes (Eq. 4) and
    line moments (Eq. 5): each moment m = r x s fixes two coordinates of the
    joint's position r, and consecutive joints share a lattice line. Joint G's
    moment gives y_G = b - a while stick FG (along x, F from E's moment) needs
    y_G = c - b; joint I's moment gives x_I = b - c against x_H = a - b. Both say

    .. math:: a + c = 2 b,

    the only condition for the polygon to close; then GH has length 2b - c = a
    and IJ has length 2b - a = c as the paper states. At c = b (so a = b = c)
    joint G falls on joint A and the polygon is no longer embedded.

    Args:
        a: Length of GH, CD, KL [length].
        b: Length of LA, BC, DE, FG, HI, JK [length].
        c: Length of AB, EF, IJ [length].

    Raises:
        ClosureConditionError: If a length is not positive and finite, if
            a + c != 2 b, or if a = b = c.

    >>> trefoil().vertices[6].tolist()   # joint G for a, b, c = 150, 100, 50
    [50.0, -50.0, -50.0]
    """
    values = {"a": a, "b": b, "c": c}
    given = f"a={a!r}, b={b!r}, c={c!r}"
    for key, value in values.items():
        if not (_is_real(value) and math.isfinite(value) and value > 0):
            raise ClosureConditionError(
                f"trefoil length {key} must be a positive finite number, got {value!r} "
                f"(given {given}; valid: a, b, c > 0 with {TREFOIL_CONDITION}, c != b)",
                TREFOIL_CONDITION,
                values,
            )
    a, b, c = float(a), float(b), float(c)
    if not math.isclose(a + c, 2.0 * b, rel_tol=GEOMETRY_TOLERANCE, abs_tol=0.0):
        raise ClosureConditionError(
            f"the trefoil closes on the lattice only if {TREFOIL_CONDITION}; got a={a!r}, "
            f"b={b!r}, c={c!r} (a + c = {a + c!r}, 2 b = {2 * b!r}); for these b and c "
            f"use a = {2 * b - c!r}",
            TREFOIL_CONDITION,
            values,
        )
    if math.isclose(b, c, rel_tol=GEOMETRY_TOLERANCE):
        raise ClosureConditionError(
            f"with a = b = c = {b!r} joint G falls on joint A and the polygon is not "
            f"embedded; {TREFOIL_CONDITION} also needs c != b (0 < c < 2 b)",
            TREFOIL_CONDITION,
            values,
        )
    vertices = [
        (0, 0, 0),  # A
        (0, c, 0),  # B
        (0, c, -b),  # C
        (a, c, -b),  # D
        (a, c - b, -b),  # E
        (a, c - b, c - b),  # F
        (a - b, c - b, c - b),  # G
        (a - b, b, c - b),  # H
        (a - b, b, -a),  # I
        (b, b, -a),  # J
        (b, 0, -a),  # K
        (b, 0, 0),  # L
    ]
    return LatticeKnot(vertices=np.array(vertices, dtype=float) + 0.0, name="trefoil")

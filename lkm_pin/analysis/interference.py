"""Link interference: every stick a capsule, distances between non-adjacent links by coal.

Each stick is the capsule of its segment and the stick radius r: the set of
points within r of the segment between its two joints. The URDF carries the
stick as a ``<cylinder>`` of radius r and the stick's length (URDF has no
capsule); the Pinocchio ``GeometryModel`` built from that collision geometry
replaces each stick cylinder by ``coal.Capsule(r, length)`` on the same frame.
The pairs that count are the n (n - 3) / 2 pairs of non-adjacent links (links
k and k+1 share joint k and always touch there), in the pair order of
``loop.pair_links`` (links (i, j) ascending); the geometry model holds no
collision pairs and nothing is stored per pair. The engine computes a pair's
distance with coal's capsule-capsule distance at the Pinocchio placements,
and finds the smallest by culling: each capsule's axis-aligned box bounds it,
and a sweep over the boxes computes only the pairs whose boxes are within
the smallest distance found so far (plus the tie tolerance), so that the
result is exactly that of all pairs, at a cost near linear in n. Joint
spheres are markers and take no part. Pairs whose distances agree within
the engine's ``tie_tolerance`` times the longest stick are a tie, decided by
the pair order, so that the pair reported is the same on every machine.

The clearance of a configuration is the smallest capsule distance

.. math:: c(q) = \\min_{|i - j| > 1} d_{ij}(q) - 2 r,

with d_ij the distance between the sticks' axes. Along a continuous motion
with c > 0 throughout, no two sticks meet, so the polygon never passes through
itself and its knot type cannot change (a change of knot type needs a
crossing change, which needs two sticks to intersect).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..engine import engine_for
from ..inputs import check_configuration
from ..model import Actuation, LoopModel


@dataclass(frozen=True)
class Clearance:
    """The closest pair of non-adjacent links at a configuration.

    Attributes:
        distance: Capsule-to-capsule distance [length]; <= 0 means they touch.
        links: The two link indices (link k runs from joint k-1 to joint k).
        names: The two links by their joints, e.g. ("CD", "EF").
    """

    distance: float
    links: tuple[int, int]
    names: tuple[str, str]

    @property
    def touching(self) -> bool:
        """Whether the two capsules touch or overlap."""
        return self.distance <= 0.0


def clearance_of(loop: LoopModel, distance: float, links: tuple[int, int]) -> Clearance:
    """A :class:`Clearance` with the links' names."""
    i, j = links
    return Clearance(float(distance), (i, j), (loop.knot.link_name(i), loop.knot.link_name(j)))


def compute_clearance(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> Clearance:
    """Smallest distance between non-adjacent stick capsules at q (loop order, default home)."""
    c = engine_for(loop, actuation).clearance(check_configuration(q, loop.labels))
    return clearance_of(loop, c.distance, (c.link1, c.link2))


def compute_distances(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Every collision pair's capsule distance at q, in the order of ``loop.pair_links``."""
    return np.asarray(engine_for(loop, actuation).distances(check_configuration(q, loop.labels)))

"""Link interference: every stick a capsule, distances between non-adjacent links by coal.

Each stick is the capsule of its segment and the stick radius r: the set of
points within r of the segment between its two joints. The URDF carries the
stick as a ``<cylinder>`` of radius r and the stick's length (URDF has no
capsule); the Pinocchio ``GeometryModel`` built from that collision geometry
replaces each stick cylinder by ``coal.Capsule(r, length)`` on the same frame,
and holds one collision pair per pair of non-adjacent links (links k and k+1
share joint k and always touch there), n (n - 3) / 2 pairs. Distances come from
``pin.computeDistances`` (coal's GJK/EPA); joint spheres are markers and take
no part.

The clearance of a configuration is the smallest capsule distance

.. math:: c(q) = \\min_{|i - j| > 1} d_{ij}(q) - 2 r,

with d_ij the distance between the sticks' axes. Along a continuous motion
with c > 0 throughout, no two sticks meet, so the polygon never passes through
itself and its knot type cannot change (a change of knot type needs a
crossing change, which needs two sticks to intersect).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from .manipulator import KnotManipulator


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


class InterferenceModel:
    """Capsules of the sticks and their non-adjacent collision pairs."""

    def __init__(self, robot: KnotManipulator) -> None:
        model = robot.model
        source = pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.COLLISION)
        self.geometry = pin.GeometryModel()
        self.links: list[int] = []
        for obj in source.geometryObjects:
            if not isinstance(obj.geometry, coal.Cylinder):
                continue  # joint spheres
            frame = model.frames[obj.parentFrame].name
            self.links.append(int(frame.split("_")[1]))
            capsule = coal.Capsule(obj.geometry.radius, 2.0 * obj.geometry.halfLength)
            self.geometry.addGeometryObject(
                pin.GeometryObject(
                    obj.name, obj.parentJoint, obj.parentFrame, obj.placement, capsule
                )
            )
        n = robot.n
        self.pairs: list[tuple[int, int]] = []
        for a in range(len(self.links)):
            for b in range(a + 1, len(self.links)):
                i, j = self.links[a], self.links[b]
                if (i - j) % n not in (1, n - 1):
                    self.geometry.addCollisionPair(pin.CollisionPair(a, b))
                    self.pairs.append((min(i, j), max(i, j)))
        self.data = pin.GeometryData(self.geometry)
        self.radius = robot.link_radius
        self._names = [robot.knot.link_name(k) for k in range(n)]

    def clearance_here(self, model: pin.Model, data: pin.Data) -> Clearance:
        """Clearance at the kinematics last computed in data (forward kinematics done)."""
        pin.updateGeometryPlacements(model, data, self.geometry, self.data)
        index = pin.computeDistances(self.geometry, self.data)
        result = self.data.distanceResults[index]
        i, j = self.pairs[index]
        return Clearance(float(result.min_distance), (i, j), (self._names[i], self._names[j]))

    def distances_here(self, model: pin.Model, data: pin.Data) -> np.ndarray:
        """All pair distances (in the order of :attr:`pairs`) at data's kinematics."""
        pin.updateGeometryPlacements(model, data, self.geometry, self.data)
        pin.computeDistances(self.geometry, self.data)
        return np.array([r.min_distance for r in self.data.distanceResults])


def compute_clearance(robot: KnotManipulator, q: ArrayLike | None = None) -> Clearance:
    """Smallest distance between non-adjacent stick capsules at q (loop order, default home)."""
    pin.forwardKinematics(robot.model, robot.data, robot.to_pinocchio(q))
    return robot.interference.clearance_here(robot.model, robot.data)

"""Lattice knots: the polygons, the named catalogue and knot-type identification."""

from .knot_type import KnotType, identify
from .lattice import GEOMETRY_TOLERANCE, LatticeKnot, trefoil

__all__ = ["GEOMETRY_TOLERANCE", "KnotType", "LatticeKnot", "identify", "trefoil"]

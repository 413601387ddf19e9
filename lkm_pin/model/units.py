"""Knot units to SI: the one scaling of a Pinocchio model to metres.

A loop model's Pinocchio model is in knot units (the paper's 150, 100, 50)
with masses in kilograms; ``length_unit`` u is metres per knot unit. In SI
every length is multiplied by u and every rotational inertia by u^2:

.. math::

    p_{SI} = u \\, p, \\qquad c_{SI} = u \\, c, \\qquad I_{SI} = u^2 I,

for joint and frame placements p [unit -> m], centres of mass c and
rotational inertias I about them [kg unit^2 -> kg m^2]; masses [kg] and
angles [rad] are unchanged. The dynamics (:mod:`lkm_pin.analysis.dynamics`)
and the MJCF writer (:mod:`lkm_pin.model.mjcf`) both use this.
"""

from __future__ import annotations

import pinocchio as pin


def scale_placement(placement: pin.SE3, unit: float) -> pin.SE3:
    """The same placement with its translation in metres (``unit`` metres per knot unit)."""
    return pin.SE3(placement.rotation, placement.translation * unit)


def scale_inertia(inertia: pin.Inertia, unit: float) -> pin.Inertia:
    """The same inertia in SI: lever [m] and rotational inertia [kg m^2]."""
    return pin.Inertia(inertia.mass, inertia.lever * unit, inertia.inertia * (unit * unit))


def scale_model(model: pin.Model, unit: float) -> pin.Model:
    """A copy of ``model`` in SI: joint and frame placements, levers and inertias scaled.

    Gravity is left as it is (set it on the copy).
    """
    out = pin.Model(model)
    for j in range(1, out.njoints):
        out.jointPlacements[j] = scale_placement(out.jointPlacements[j], unit)
    for j in range(out.njoints):
        out.inertias[j] = scale_inertia(out.inertias[j], unit)
    for frame in out.frames:
        frame.placement = scale_placement(frame.placement, unit)
    return out

"""The mass model: solid sticks, point masses at joints and a payload, in kilograms.

Units. The knot, and so the Pinocchio model, is in knot units; dynamics are
in SI through ``length_unit``, the metres in one knot unit (default 0.001: the
paper's trefoil, longest stick 150 units, measures 150 mm). Masses are in kg
(``density`` in kg/m^3), and the inertias written into the model and the URDF
are in kg * unit^2, so the file is consistent in (kg, knot unit, s): a URDF
consumer that takes its lengths for metres sees the same robot scaled by
1 / length_unit. :mod:`lkm_pin.analysis.dynamics` scales the model to metres;
the MJCF (:mod:`lkm_pin.model.mjcf`) is written in metres.

What each link carries (:func:`link_inertias`, in the fixed frame at home):

* its stick, a solid cylinder of radius ``link_radius``: mass
  rho pi (r u)^2 (l u), about its midpoint m r^2 / 2 along the stick and
  m (3 r^2 + l^2) / 12 across it;
* the point masses of the joints whose spheres it carries
  (:func:`~lkm_pin.model.urdf.sphere_joints`), at the joints' vertices. A joint's
  vertex lies on its axis, fixed in both links it joins, so the dynamics do not
  depend on which of the two carries it (nor, so, on the cut);
* the end-effector link also the payload, a point mass at ``payload_point``.

The cut link is two bodies welded together in the tree: its ghost and its real
half each carry half of its inertia (same centre, half the mass and half the
rotational inertia), so the total is counted once and both bodies have
positive mass, which constrained dynamics (Pinocchio's ``constraintDynamics``)
and MuJoCo's welds need.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import InputError
from ..inputs import check_positive
from ..knots import LatticeKnot
from .layout import TreeLayout, sphere_joints

#: Metres per knot unit unless given (the paper's trefoil measures 150 mm).
DEFAULT_LENGTH_UNIT = 1e-3
#: Stick density unless given [kg/m^3] (aluminium).
DEFAULT_DENSITY = 2700.0
#: Standard gravity [m/s^2], along -z of the fixed frame unless given.
STANDARD_GRAVITY = 9.81

#: A joint-mass specification: one mass for every joint, a mapping label -> mass,
#: or one mass per joint in loop order [kg].
JointMassSpec = float | Mapping[str, float] | Sequence[float] | NDArray[np.float64] | None


def check_gravity(gravity: object) -> NDArray[np.float64]:
    """Gravity as 3 finite real numbers (x, y, z) [m/s^2], no booleans or strings."""
    expected = "3 finite numbers (x, y, z) [m/s^2]"
    if isinstance(gravity, (str, bytes)):
        raise InputError("gravity", gravity, expected)
    try:
        values = [float(g) for g in gravity if not isinstance(g, (bool, np.bool_))]  # type: ignore[attr-defined]
        count = len(gravity)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError("gravity", gravity, expected) from None
    if count != 3 or len(values) != 3 or not all(math.isfinite(g) for g in values):
        raise InputError("gravity", gravity, expected)
    return np.array(values)


def _nonnegative(name: str, value: object) -> float:
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating, np.integer))
        and math.isfinite(value)
        and value >= 0.0
    ):
        raise InputError(name, value, "a finite mass >= 0 [kg]")
    return float(value)


def parse_joint_masses(labels: Sequence[str], masses: JointMassSpec) -> tuple[float, ...]:
    """Point masses at the joints [kg] in loop order, from any :data:`JointMassSpec` form."""
    n = len(labels)
    if masses is None:
        return (0.0,) * n
    if isinstance(masses, (int, float, np.floating, np.integer)) and not isinstance(masses, bool):
        value = _nonnegative("joint_masses", masses)
        return (value,) * n
    if isinstance(masses, Mapping):
        out = [0.0] * n
        for label, value in masses.items():
            if label not in labels:
                raise InputError(
                    "joint_masses", masses, f"a mapping from joint labels {''.join(labels)} to kg"
                )
            out[labels.index(label)] = _nonnegative(f"joint_masses[{label!r}]", value)
        return tuple(out)
    if isinstance(masses, (str, bytes)):
        raise InputError("joint_masses", masses, "a mass [kg], a mapping label -> kg or n masses")
    try:
        values = list(masses)  # type: ignore[arg-type]
    except TypeError:
        raise InputError(
            "joint_masses", masses, "a mass [kg], a mapping label -> kg or n masses"
        ) from None
    if len(values) != n:
        raise InputError("joint_masses", masses, f"{n} masses [kg], one per joint in loop order")
    return tuple(_nonnegative(f"joint_masses[{i}]", v) for i, v in enumerate(values))


@dataclass(frozen=True)
class MassModel:
    """What the links weigh: stick density, joint point masses and a payload.

    Attributes:
        length_unit: Metres per knot unit.
        density: Stick density [kg/m^3].
        joint_masses: Point mass at each joint's vertex [kg], loop order (actuators).
        payload: Point mass on the end-effector link [kg].
        payload_point: Where the payload sits, in the fixed frame at home [knot
            units]; None for the midpoint of the end-effector link's stick.
    """

    length_unit: float = DEFAULT_LENGTH_UNIT
    density: float = DEFAULT_DENSITY
    joint_masses: tuple[float, ...] = ()
    payload: float = 0.0
    payload_point: tuple[float, float, float] | None = field(default=None)

    @classmethod
    def of(
        cls,
        labels: Sequence[str],
        *,
        length_unit: float = DEFAULT_LENGTH_UNIT,
        density: float = DEFAULT_DENSITY,
        joint_masses: JointMassSpec = None,
        payload: float = 0.0,
        payload_point: Sequence[float] | NDArray[np.float64] | None = None,
    ) -> MassModel:
        """A checked mass model for a loop with these joint labels.

        Raises:
            InputError: Naming the option and what is valid.
        """
        check_positive("length_unit", length_unit)
        check_positive("density", density)
        point = None
        if payload_point is not None:
            try:
                array = np.array(payload_point, dtype=float)
            except (TypeError, ValueError):
                array = np.full(0, np.nan)
            if array.shape != (3,) or not np.isfinite(array).all():
                raise InputError(
                    "payload_point", payload_point, "3 finite coordinates [knot units] or None"
                )
            point = (float(array[0]), float(array[1]), float(array[2]))
        return cls(
            float(length_unit),
            float(density),
            parse_joint_masses(labels, joint_masses),
            _nonnegative("payload", payload),
            point,
        )

    def stick(self, knot: LatticeKnot, k: int, radius: float) -> pin.Inertia:
        """Link k's solid cylinder in the fixed frame at home [kg, knot unit]."""
        start, stick = knot.vertices[(k - 1) % knot.n], knot.sticks[(k - 1) % knot.n]
        length = float(np.linalg.norm(stick))
        u = self.length_unit
        mass = self.density * math.pi * (radius * u) ** 2 * (length * u)
        along = np.zeros(3)
        along[int(np.argmax(np.abs(stick)))] = 1.0
        axial = 0.5 * mass * radius**2
        across = mass * (3.0 * radius**2 + length**2) / 12.0
        moments = np.where(along > 0.0, axial, across)
        return pin.Inertia(mass, start + 0.5 * stick, np.diag(moments))

    def payload_centre(self, knot: LatticeKnot, end_effector_link: int) -> NDArray[np.float64]:
        """Where the payload sits, fixed frame at home [knot units]."""
        if self.payload_point is not None:
            return np.array(self.payload_point)
        k = end_effector_link
        return knot.vertices[(k - 1) % knot.n] + 0.5 * knot.sticks[(k - 1) % knot.n]


def link_inertias(
    knot: LatticeKnot,
    layout: TreeLayout,
    end_effector_link: int,
    radius: float,
    mass: MassModel,
) -> list[pin.Inertia]:
    """Each whole link's inertia in the fixed frame at home [kg, knot unit], link order.

    Stick, joint point masses (on the links that carry the joints' spheres) and,
    on the end-effector link, the payload (see the module docstring).
    """
    carried = sphere_joints(layout)
    masses = mass.joint_masses or (0.0,) * knot.n
    out = []
    for k in range(knot.n):
        inertia = mass.stick(knot, k, radius)
        for j in carried[k]:
            if masses[j] > 0.0:
                inertia = inertia + pin.Inertia(masses[j], knot.vertices[j], np.zeros((3, 3)))
        if k == end_effector_link and mass.payload > 0.0:
            centre = mass.payload_centre(knot, end_effector_link)
            inertia = inertia + pin.Inertia(mass.payload, centre, np.zeros((3, 3)))
        out.append(inertia)
    return out


def body_inertias(
    knot: LatticeKnot,
    layout: TreeLayout,
    end_effector_link: int,
    radius: float,
    mass: MassModel,
) -> dict[int | str, pin.Inertia]:
    """What each body of the tree carries, in the fixed frame at home [kg, knot unit].

    Keys: link index k for the links, "ghost" for the ghost of the closed link,
    which with the real closed link shares that link's inertia half and half.
    """
    links = link_inertias(knot, layout, end_effector_link, radius, mass)
    out: dict[int | str, pin.Inertia] = dict(enumerate(links))
    closed = links[layout.closed_link]
    half = pin.Inertia(0.5 * closed.mass, closed.lever, 0.5 * closed.inertia)
    out[layout.closed_link] = half
    out["ghost"] = pin.Inertia(half)
    return out


def check_masses(radius: float, mass: MassModel, knot: LatticeKnot) -> None:
    """Raise unless every stick's mass and inertia are finite and non-zero."""
    with np.errstate(over="ignore", under="ignore"):
        r = np.float64(radius)
        ell = np.float64(float(knot.lengths.min()))
        big = np.float64(float(knot.lengths.max()))
        u = np.float64(mass.length_unit)
        smallest = np.float64(mass.density) * np.pi * (r * u) ** 2 * (ell * u)
        largest = np.float64(mass.density) * np.pi * (r * u) ** 2 * (big * u)
        inertia = largest * (3.0 * r * r + big * big)
        axial = smallest * r * r
    if not (np.isfinite(inertia) and smallest > 0.0 and axial > 0.0):
        raise InputError(
            "density, link_radius, length_unit",
            (mass.density, radius, mass.length_unit),
            "values for which stick masses and inertias are finite and non-zero",
        )

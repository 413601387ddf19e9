"""Twists and screw coordinates in the paper's convention.

The paper writes a twist as :math:`(\\omega; v_O)`: angular velocity first, then
the velocity of the body point at the fixed frame's origin O (joint A). A
revolute joint with unit axis s through point r has the unit screw
:math:`(s; r \\times s)` (Eq. 2). Pinocchio orders spatial motions the other
way round, :math:`(v; \\omega)`. This module is the only place where the two
orders meet.

For a twist with :math:`\\omega \\ne 0`:

.. math::

    h = \\frac{\\omega \\cdot v_O}{\\omega \\cdot \\omega}, \\qquad
    p = \\frac{\\omega \\times v_O}{\\omega \\cdot \\omega}, \\qquad
    A = \\lVert \\omega \\rVert,

the pitch h [length/rad], the point p of the screw axis closest to O
[length] and the amplitude A [rad/s]. A body point on the axis moves with
velocity :math:`h \\omega` along it. For :math:`\\omega = 0` the twist is a pure
translation: infinite pitch, amplitude :math:`\\lVert v \\rVert`, no axis point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

#: Relative tolerance deciding "no rotation" and "zero pitch" in :attr:`Twist.kind`.
TWIST_TOLERANCE = 1e-9

TwistKind = Literal["rotation", "translation", "screw", "zero"]


def swap_halves(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Swap the first and last three rows: (v; w) <-> (w; v).

    Works on 6-vectors and on 6 x k matrices; it is its own inverse.
    """
    return np.concatenate((x[3:6], x[0:3]), axis=0)


@dataclass(frozen=True, eq=False)
class Twist:
    """A twist in the paper's order (omega; v_O).

    Attributes:
        angular: omega [rad/s], shape (3,).
        linear: v_O, velocity of the body point at the fixed frame's origin
            [length/s], shape (3,).
        length_scale: A length of the mechanism [length], used only to make
            the "no rotation" test in :attr:`kind` unit-free.
    """

    angular: NDArray[np.float64]
    linear: NDArray[np.float64]
    length_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("angular", "linear"):
            value = np.array(getattr(self, name), dtype=float).reshape(3)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_vector(cls, twist: ArrayLike, length_scale: float = 1.0) -> Twist:
        """From a 6-vector in the paper's order (omega; v_O)."""
        return cls.own(np.array(twist, dtype=float).reshape(6), length_scale)

    @classmethod
    def own(cls, x: NDArray[np.float64], length_scale: float = 1.0) -> Twist:
        """From a float 6-vector (omega; v_O) that the twist takes over (made read-only)."""
        x.setflags(write=False)
        out = object.__new__(cls)
        # The frozen dataclass's fields, set at once (its __setattr__ refuses).
        out.__dict__.update(angular=x[:3], linear=x[3:], length_scale=length_scale)
        return out

    @classmethod
    def from_motion(cls, motion: pin.Motion, length_scale: float = 1.0) -> Twist:
        """From a Pinocchio spatial motion expressed in the fixed frame."""
        return cls(motion.angular, motion.linear, length_scale)

    @property
    def vector(self) -> NDArray[np.float64]:
        """The 6-vector (omega; v_O)."""
        return np.concatenate((self.angular, self.linear))

    def to_motion(self) -> pin.Motion:
        """As a Pinocchio ``Motion`` (linear, angular)."""
        return pin.Motion(self.linear, self.angular)

    @property
    def _no_rotation(self) -> bool:
        w = float(np.linalg.norm(self.angular))
        v = float(np.linalg.norm(self.linear))
        return w * self.length_scale <= TWIST_TOLERANCE * v or w == 0.0

    @property
    def amplitude(self) -> float:
        """|omega| [rad/s]; |v| [length/s] for a pure translation."""
        if self._no_rotation:
            return float(np.linalg.norm(self.linear))
        return float(np.linalg.norm(self.angular))

    @property
    def pitch(self) -> float:
        """Omega . v / omega . omega [length/rad]; inf for a pure translation, nan for zero."""
        if self._no_rotation:
            return math.inf if np.any(self.linear != 0.0) else math.nan
        w = self.angular
        return float(w @ self.linear / (w @ w))

    @property
    def axis_point(self) -> NDArray[np.float64] | None:
        """Point of the screw axis closest to the origin [length]; None without rotation."""
        if self._no_rotation:
            return None
        w = self.angular
        return np.asarray(np.cross(w, self.linear) / (w @ w), dtype=float)

    @property
    def direction(self) -> NDArray[np.float64] | None:
        """Unit direction of the screw axis (of v for a translation); None for zero."""
        if self._no_rotation:
            v = float(np.linalg.norm(self.linear))
            return self.linear / v if v > 0.0 else None
        return self.angular / float(np.linalg.norm(self.angular))

    @property
    def kind(self) -> TwistKind:
        """'rotation' (zero pitch), 'translation' (no rotation), 'screw', or 'zero'."""
        w = float(np.linalg.norm(self.angular))
        v = float(np.linalg.norm(self.linear))
        if w == 0.0 and v == 0.0:
            return "zero"
        if self._no_rotation:
            return "translation"
        if abs(float(self.angular @ self.linear)) <= TWIST_TOLERANCE * w * max(
            v, w * self.length_scale
        ):
            return "rotation"
        return "screw"

    def __repr__(self) -> str:
        w = np.array2string(self.angular, precision=6, suppress_small=True)
        v = np.array2string(self.linear, precision=6, suppress_small=True)
        return f"Twist(angular={w}, linear={v}, kind={self.kind!r})"

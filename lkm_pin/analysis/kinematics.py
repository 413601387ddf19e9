"""Position kinematics of the closed chain: joint positions and the end-effector placement."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..engine import engine_for
from ..inputs import check_configuration
from ..model import Actuation, LoopModel


def compute_placements(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> tuple[NDArray[np.float64], pin.SE3]:
    """(n, 3) joint positions in loop order [length] and the end-effector placement oMe."""
    result = engine_for(loop, actuation).placements(check_configuration(q, loop.labels))
    return result.joint_positions, pin.SE3(result.end_effector)


def compute_joint_positions(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> NDArray[np.float64]:
    """(n, 3) positions of the joints in loop order [length] (the vertices at home)."""
    return compute_placements(loop, actuation, q)[0]


def compute_end_effector_placement(
    loop: LoopModel, actuation: Actuation, q: ArrayLike | None = None
) -> pin.SE3:
    """Placement oMe of the end-effector link frame in the fixed frame."""
    return compute_placements(loop, actuation, q)[1]

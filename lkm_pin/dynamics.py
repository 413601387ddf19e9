"""Dynamics of a knot manipulator: torques, inverse dynamics and simulation (SI units).

The functions take a :class:`~lkm_pin.KnotManipulator`; the computation and its
derivation are in :mod:`lkm_pin.analysis.dynamics`.

>>> import lkm_pin
>>> robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
>>> sim = lkm_pin.dynamics.simulate(robot, robot.solve_closure([0.1] * 6), duration=0.01)
>>> len(sim), sim.configurations.shape
(11, (11, 12))
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from numpy.typing import ArrayLike

from .analysis.dynamics import (
    DEFAULT_GRAVITY,
    InverseDynamics,
    MassProperties,
    Simulation,
    Torque,
)
from .errors import InputError, SimulationError

if TYPE_CHECKING:
    from .manipulator import KnotManipulator


def _robot(robot: object) -> KnotManipulator:
    from .manipulator import KnotManipulator

    if not isinstance(robot, KnotManipulator):
        raise InputError("robot", robot, "a KnotManipulator")
    return robot


def simulate(
    robot: KnotManipulator,
    q0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
    torque: Torque = None,
    duration: float = 1.0,
    dt: float = 1e-3,
    *,
    gravity: ArrayLike | None = None,
    check_interference: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Simulation:
    """Simulate the closed loop from q0 (see :func:`lkm_pin.analysis.dynamics.simulate`).

    Raises:
        SimulationError: Before a singular J_p, a joint limit or an interference.
    """
    return _robot(robot).simulate(
        q0,
        v0,
        torque,
        duration,
        dt,
        gravity=gravity,
        check_interference=check_interference,
        progress=progress,
    )


__all__ = [
    "DEFAULT_GRAVITY",
    "InverseDynamics",
    "MassProperties",
    "Simulation",
    "SimulationError",
    "simulate",
]

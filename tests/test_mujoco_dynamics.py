"""The package's dynamics against MuJoCo, an engine written elsewhere, on the exported MJCF.

MuJoCo closes the loop with a soft weld (time constant 2 dt, impedance 0.9999,
:mod:`lkm_pin.model.mjcf`) and integrates with RK4 at the same step, so its
trajectory differs from the rigid loop's by an error that vanishes with the
step. The tolerance is derived from that: from MuJoCo runs at dt and dt / 2
(weld time constant halved with it), assuming the error behaves as C dt^p
with the order p measured from three steps, the error at dt is
|q(dt) - q(dt/2)| / (1 - 2^-p); the package's own error is estimated the same
way from its runs at dt and dt / 2 (RK4, p = 4). The comparison asserts that
the package and MuJoCo agree within twice the sum of the two estimates.
"""

from __future__ import annotations

import mujoco
import mujoco_oracle as oracle
import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis.dynamics import independent_joints


@pytest.fixture(scope="module")
def robot():
    return lkm_pin.KnotManipulator(lkm_pin.trefoil())


def _angle_difference(a, b):
    return float(np.abs(np.angle(np.exp(1j * (a - b)))).max())


def test_gravity_torques_match_what_mujoco_needs_to_hold_the_loop(robot):
    """At 5 closed configurations, to 1e-9 relative: mj_inverse and MuJoCo's weld Jacobian."""
    model, _ = oracle.load(robot)
    rng = np.random.default_rng(21)
    checked = 0
    while checked < 5:
        try:
            q = robot.solve_closure(rng.uniform(-0.3, 0.3, 6))
        except lkm_pin.ClosureError:
            continue
        expected = oracle.holding_torques(model, robot.loop, robot.active_indices, q)
        got = robot.gravity_torques(q)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.abs(expected).max())
        checked += 1


@pytest.fixture(scope="module")
def start(robot):
    """A free fall that swings without chaos: 0.3 rad on six joints from the hanging rest.

    The rest is found by simulating with damping on the active joints for 6 s;
    the start is closed in the chart of joints that is well conditioned there.
    """
    damping = 0.002  # N m s / rad
    active = list(robot.active_indices)
    settled = robot.simulate(
        np.zeros(robot.n),
        torque=lambda t, q, v: -damping * v[active],
        duration=6.0,
        dt=1e-3,
        check_interference=False,
    )
    rest = settled.configurations[-1]
    assert settled.kinetic[-1] < 1e-6 * abs(settled.potential[-1])
    chart = independent_joints(robot.loop_jacobian(rest), robot.loop.scale, 6)
    other = robot.replace(active=list(chart))
    return other.solve_closure(rest[list(chart)] + 0.3, q_guess=rest)


def _mujoco_fall(robot, q0, dt):
    model = mujoco.MjModel.from_xml_string(robot.to_mjcf(timestep=dt, integrator="RK4"))
    _, Q, violation = oracle.free_fall(model, robot.loop, q0, 1.0)
    return Q[:: round(1e-3 / dt)], violation


def test_free_fall_agrees_with_mujoco_over_one_second(robot, start):
    ours = robot.simulate(start, duration=1.0, dt=1e-3, check_interference=False).configurations
    finer = robot.simulate(start, duration=1.0, dt=5e-4, check_interference=False).configurations
    assert np.ptp(ours, axis=0).max() > 1.0  # a large motion, not a small oscillation
    runs = {dt: _mujoco_fall(robot, start, dt) for dt in (1e-3, 5e-4, 2.5e-4)}
    coarse, middle, fine = (runs[dt][0] for dt in (1e-3, 5e-4, 2.5e-4))
    first, second = _angle_difference(coarse, middle), _angle_difference(middle, fine)
    order = np.log2(first / second)
    assert 1.5 < order < 2.5, order  # MuJoCo converges at second order in dt here
    mujoco_error = first / (1 - 2.0**-order)
    own_error = _angle_difference(ours, finer[::2]) / (1 - 2.0**-4)
    tolerance = 2 * (mujoco_error + own_error)
    assert tolerance < 1e-4  # a derived tolerance, and a tight one: measured 4e-5
    assert _angle_difference(ours, coarse) <= tolerance
    # MuJoCo converges to the package's trajectory as its step (and weld softness) shrink.
    assert _angle_difference(ours, fine) < _angle_difference(ours, middle) / 3
    assert max(violation for _, violation in runs.values()) < 1e-5

"""Twists: pitch, amplitude, axis and kind, checked against their geometric meaning."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from lkm_pin.screws import Twist, swap_halves


def _point_velocity(twist: Twist, point: np.ndarray) -> np.ndarray:
    """Velocity of the body point at `point` for a twist (w; v_O): v_O + w x point."""
    return twist.linear + np.cross(twist.angular, point)


@pytest.mark.parametrize("seed", range(5))
def test_axis_point_moves_along_the_axis_at_pitch_times_omega(seed):
    """On the screw axis the velocity is h w; off it, it has a component across w."""
    rng = np.random.default_rng(seed)
    twist = Twist(rng.normal(size=3), rng.normal(size=3) * 10)
    p = twist.axis_point
    assert p is not None
    np.testing.assert_allclose(_point_velocity(twist, p), twist.pitch * twist.angular, atol=1e-12)
    assert abs(p @ twist.angular) < 1e-12  # closest point to O is perpendicular to w
    off = p + np.cross(twist.angular, [1.0, 0.0, 0.0])
    assert np.linalg.norm(np.cross(_point_velocity(twist, off), twist.angular)) > 1e-6


def test_pure_rotation_about_a_line():
    """A rotation about the line through p along w has zero pitch and axis point p."""
    w, p = np.array([0.0, 0.0, 2.0]), np.array([1.0, -3.0, 0.0])
    twist = Twist(w, np.cross(p, w))  # v_O = -w x p
    assert twist.kind == "rotation"
    assert twist.pitch == pytest.approx(0.0, abs=1e-15)
    assert twist.amplitude == pytest.approx(2.0)
    np.testing.assert_allclose(twist.axis_point, p)


def test_pure_translation():
    """No rotation: infinite pitch, amplitude |v|, no axis point, direction of v."""
    twist = Twist([0, 0, 0], [3.0, 0, 4.0])
    assert twist.kind == "translation"
    assert twist.pitch == math.inf
    assert twist.amplitude == pytest.approx(5.0)
    assert twist.axis_point is None
    np.testing.assert_allclose(twist.direction, [0.6, 0, 0.8])


def test_zero_twist():
    """The zero twist is of kind 'zero' with undefined (nan) pitch."""
    twist = Twist(np.zeros(3), np.zeros(3))
    assert twist.kind == "zero"
    assert math.isnan(twist.pitch)


def test_general_screw_kind():
    """W . v != 0 is a screw, with pitch w.v / w.w."""
    twist = Twist([0, 0, 1.0], [0, 0, 0.5])
    assert twist.kind == "screw"
    assert twist.pitch == pytest.approx(0.5)


def test_pinocchio_round_trip():
    """to_motion / from_motion swap the (w; v) and Pinocchio's (v; w) orders consistently."""
    twist = Twist([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])
    motion = twist.to_motion()
    np.testing.assert_array_equal(motion.vector, [4, 5, 6, 1, 2, 3])
    np.testing.assert_array_equal(Twist.from_motion(motion).vector, twist.vector)
    np.testing.assert_array_equal(swap_halves(motion.vector), twist.vector)


def test_pitch_is_invariant_under_change_of_frame():
    """Pitch and amplitude are properties of the screw, not of the frame it is written in."""
    twist = Twist([0.3, -0.2, 0.9], [1.0, 2.0, -0.5])
    M = pin.SE3(pin.exp3(np.array([0.4, -1.0, 0.2])), np.array([3.0, -1.0, 2.0]))
    moved = Twist.from_motion(M.act(twist.to_motion()))
    assert moved.pitch == pytest.approx(twist.pitch, rel=1e-12)
    assert moved.amplitude == pytest.approx(twist.amplitude, rel=1e-12)

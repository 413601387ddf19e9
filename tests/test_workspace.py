"""Workspace sampling: what is kept is closed, collision-free, within limits; reproducible."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis import workspace
from lkm_pin.errors import StopReason
from reference import poe_reference, stick_distances


@pytest.fixture(scope="module")
def sampled():
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), joint_limits=(-1.0, 1.0))
    return robot, workspace.sample(robot.loop, robot.actuation, 96, 0.3, seed=3, progress=False)


def test_kept_samples_are_closed_collision_free_and_within_limits(sampled):
    """Every kept configuration closes (PoE check), keeps its actives, has clearance > 0."""
    robot, result = sampled
    k = result.summary.kept
    assert 0 < k <= 96
    assert result.configurations.shape == (k, 12) and result.poses.shape == (k, 4, 4)
    assert result.positions.shape == (k, 3) and len(result.reasons) == 96
    assert sum(reason is None for reason in result.reasons) == k
    assert all(reason is None or isinstance(reason, StopReason) for reason in result.reasons)
    np.testing.assert_array_equal(result.configurations[:, [0, 1, 2, 9, 10, 11]], result.active)
    for q in result.configurations[::8]:
        assert np.linalg.norm(poe_reference(robot.knot, q, 5)[0]) < 1e-9
        assert min(stick_distances(robot, q).values()) > 2 * robot.link_radius
        assert np.all(np.abs(q) <= 1.0)


def test_poses_are_the_end_effector_placements(sampled):
    """poses[i] is the placement of link 6; positions its translation."""
    robot, result = sampled
    for q, T in zip(result.configurations[:5], result.poses[:5], strict=True):
        np.testing.assert_allclose(robot.end_effector_placement(q).homogeneous, T, atol=1e-12)
    np.testing.assert_array_equal(result.positions, result.poses[:, :3, 3])


def test_summary_agrees_with_the_samples(sampled):
    """Ranges, rotation and rejection counts follow from the kept samples and the reasons."""
    robot, result = sampled
    s = result.summary
    np.testing.assert_allclose(s.position_min, result.positions.min(axis=0))
    np.testing.assert_allclose(s.position_max, result.positions.max(axis=0))
    home = robot.end_effector_placement().rotation
    cosines = [(np.trace(home.T @ T[:3, :3]) - 1) / 2 for T in result.poses]
    angles = np.arccos(np.clip(cosines, -1, 1))
    assert s.max_rotation == pytest.approx(angles.max(), abs=1e-6)
    rotations = workspace.rotation_angles(result, robot.loop, robot.actuation)
    np.testing.assert_allclose(rotations, angles, rtol=0, atol=1e-6)
    assert sum(s.rejected.values()) == s.samples - s.kept
    assert set(s.rejected) == set(StopReason)
    assert s.rejected == {r: result.reasons.count(r) for r in StopReason}
    for reason, count in s.rejected.items():
        assert (f"{reason.value} {count}" in str(s)) == (count > 0)
    box = np.prod(s.position_range)
    assert 0 < s.hull_volume <= box
    assert "convex hull volume" in str(s)


def test_same_seed_same_result_whatever_the_executor(sampled):
    """Serial, a thread pool and a process pool of 2 give identical results."""
    robot, serial = sampled
    for pool in (ThreadPoolExecutor(2), ProcessPoolExecutor(2)):
        with pool:
            other = workspace.sample(
                robot.loop, robot.actuation, 96, 0.3, seed=3, executor=pool, progress=False
            )
        assert other.reasons == serial.reasons
        np.testing.assert_array_equal(other.configurations, serial.configurations)


def test_limits_and_interference_reasons():
    """Tight limits reject by 'joint limit'; without the interference check none is by it."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    table = np.tile([-0.2, 0.2], (12, 1))
    limited = workspace.sample(
        robot.loop, robot.actuation, 32, 0.3, limits=table, seed=1, progress=False
    )
    assert limited.summary.rejected[StopReason.JOINT_LIMIT] > 0
    assert limited.reasons.count(StopReason.JOINT_LIMIT) > 0
    assert np.all(np.abs(limited.configurations) <= 0.2)
    assert robot.joint_limits[0, 1] == np.inf  # the robot's own loop model is unchanged
    free = workspace.sample(
        robot.loop, robot.actuation, 32, 0.3, seed=1, check_interference=False, progress=False
    )
    assert free.summary.rejected[StopReason.INTERFERENCE] == 0
    checked = workspace.sample(robot.loop, robot.actuation, 32, 0.3, seed=1, progress=False)
    assert free.summary.kept >= checked.summary.kept


def test_facade_takes_limits_in_any_joint_limits_form():
    """sample_workspace with a (lower, upper) pair gives the outcome of the (n, 2) table."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    table = np.tile([-0.2, 0.2], (12, 1))
    by_table = workspace.sample(
        robot.loop, robot.actuation, 16, 0.3, limits=table, seed=1, progress=False
    )
    by_pair = robot.sample_workspace(16, 0.3, limits=(-0.2, 0.2), seed=1, progress=False)
    assert by_pair.reasons == by_table.reasons
    np.testing.assert_allclose(by_pair.configurations, by_table.configurations, atol=1e-12)


@pytest.mark.parametrize("limits", [(-0.2, 0.2), np.tile([-0.2, 0.2], (11, 1)), "abc"])
def test_bad_limit_tables_are_rejected(limits):
    """Limits that are not an (n, 2) table are an InputError naming them."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    with pytest.raises(lkm_pin.InputError, match="limits"):
        workspace.sample(robot.loop, robot.actuation, 4, 0.1, limits=limits, progress=False)


def test_progress_is_reported(sampled):
    """A progress callback sees every chunk, ending at the total."""
    robot, _ = sampled
    seen = []
    workspace.sample(
        robot.loop, robot.actuation, 70, 0.1, seed=0, progress=lambda done, total: seen.append(done)
    )
    assert seen[-1] == 70 and seen == sorted(seen)


@pytest.mark.parametrize(("n", "spread"), [(0, 0.3), (10, 0.0), (10, -1.0), (2.5, 0.3)])
def test_bad_sampling_inputs(n, spread):
    """A non-positive count or range is an InputError."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    with pytest.raises(lkm_pin.InputError):
        workspace.sample(robot.loop, robot.actuation, n, spread)


def test_plot_writes_a_png(sampled, tmp_path):
    """The plot is a PNG with the four panels' pixels."""
    from PIL import Image

    robot, result = sampled
    path = workspace.plot(result, robot.loop, robot.actuation, tmp_path / "ws.png")
    width, height = Image.open(path).size
    assert width > 500 and height > 500


def test_singularity_rejections_are_counted_as_such():
    """Samples stopped by a fold count as singularities, not as failed convergence."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    result = workspace.sample(
        robot.loop, robot.actuation, 60, 0.8, seed=5, check_interference=False, progress=False
    )
    assert result.summary.rejected[StopReason.SINGULARITY] > 0
    assert result.summary.rejected[StopReason.NO_CONVERGENCE] == 0


@pytest.mark.parametrize("spread", [[0.1, 0.2], "abc", [[0.1] * 6]])
def test_bad_active_range_shapes(spread):
    """An active range of the wrong shape is an InputError."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    with pytest.raises(lkm_pin.InputError, match="active_range"):
        workspace.sample(robot.loop, robot.actuation, 5, spread)


def test_numpy_integer_counts_are_accepted():
    """N may be a numpy integer."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    assert (
        workspace.sample(
            robot.loop, robot.actuation, np.int64(3), 0.05, progress=False
        ).summary.samples
        == 3
    )

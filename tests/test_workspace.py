"""Workspace sampling: what is kept is closed, collision-free, within limits; reproducible."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

import lkm_pin
from lkm_pin import workspace
from reference import poe_reference, stick_distances


@pytest.fixture(scope="module")
def sampled():
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), joint_limits=(-1.0, 1.0))
    return robot, workspace.sample(robot, 96, 0.3, seed=3, progress=False)


def test_kept_samples_are_closed_collision_free_and_within_limits(sampled):
    """Every kept configuration closes (PoE check), keeps its actives, has clearance > 0."""
    robot, result = sampled
    k = result.summary.kept
    assert 0 < k <= 96
    assert result.configurations.shape == (k, 12) and result.poses.shape == (k, 4, 4)
    assert result.positions.shape == (k, 3) and len(result.reasons) == 96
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
    assert s.max_rotation == pytest.approx(np.arccos(np.clip(min(cosines), -1, 1)), abs=1e-6)
    assert sum(s.rejected.values()) == s.samples - s.kept
    assert s.rejected == {r: result.reasons.count(r) for r in workspace.REASONS}
    box = np.prod(s.position_range)
    assert 0 < s.hull_volume <= box
    assert "convex hull volume" in str(s)


def test_same_seed_same_result_whatever_the_executor(sampled):
    """Serial, a thread pool and a process pool of 2 give identical results."""
    robot, serial = sampled
    for pool in (ThreadPoolExecutor(2), ProcessPoolExecutor(2)):
        with pool:
            other = workspace.sample(robot, 96, 0.3, seed=3, executor=pool, progress=False)
        assert other.reasons == serial.reasons
        np.testing.assert_array_equal(other.configurations, serial.configurations)


def test_limits_and_interference_reasons():
    """Tight limits reject by 'joint limit'; without the interference check none is by it."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    limited = workspace.sample(robot, 32, 0.3, limits=(-0.2, 0.2), seed=1, progress=False)
    assert limited.summary.rejected["joint limit"] > 0
    assert np.all(np.abs(limited.configurations) <= 0.2)
    free = workspace.sample(robot, 32, 0.3, seed=1, check_interference=False, progress=False)
    assert free.summary.rejected["interference"] == 0
    assert (
        free.summary.kept >= workspace.sample(robot, 32, 0.3, seed=1, progress=False).summary.kept
    )


def test_progress_is_reported(sampled):
    """A progress callback sees every chunk, ending at the total."""
    robot, _ = sampled
    seen = []
    workspace.sample(robot, 70, 0.1, seed=0, progress=lambda done, total: seen.append(done))
    assert seen[-1] == 70 and seen == sorted(seen)


@pytest.mark.parametrize(("n", "spread"), [(0, 0.3), (10, 0.0), (10, -1.0), (2.5, 0.3)])
def test_bad_sampling_inputs(n, spread):
    """A non-positive count or range is an InputError."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    with pytest.raises(lkm_pin.InputError):
        workspace.sample(robot, n, spread)


def test_plot_writes_a_png(sampled, tmp_path):
    """The plot is a PNG with the four panels' pixels."""
    from PIL import Image

    robot, result = sampled
    path = workspace.plot(result, robot, tmp_path / "ws.png")
    width, height = Image.open(path).size
    assert width > 500 and height > 500


def test_singularity_rejections_are_counted_as_such():
    """Samples stopped by a fold count as singularities, not as failed convergence."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    result = workspace.sample(robot, 60, 0.8, seed=5, check_interference=False, progress=False)
    assert result.summary.rejected["singularity"] > 0
    assert result.summary.rejected["no convergence"] == 0


@pytest.mark.parametrize("spread", [[0.1, 0.2], "abc", [[0.1] * 6]])
def test_bad_active_range_shapes(spread):
    """An active range of the wrong shape is an InputError."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    with pytest.raises(lkm_pin.InputError, match="active_range"):
        workspace.sample(robot, 5, spread)


def test_numpy_integer_counts_are_accepted():
    """N may be a numpy integer."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    assert workspace.sample(robot, np.int64(3), 0.05, progress=False).summary.samples == 3

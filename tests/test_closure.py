"""Finite motion: closure solve, assembly modes, tracking and singularity reports."""

from __future__ import annotations

import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis import closure
from lkm_pin.engine import DEFAULT_SETTINGS
from lkm_pin.errors import ClosureError, InputError, StopReason, TrackingError
from reference import paper_jacobian, poe_reference

#: The solve must close the loop to this (issue requirement), raw 6D norm.
CLOSED = 1e-10
ACTIVE, PASSIVE = [0, 1, 2, 9, 10, 11], [3, 4, 5, 6, 7, 8]
#: A direction of active motion from home that runs into a singularity near 0.87.
TOWARD_SINGULARITY = np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])


def _reachable(robot, count, seed, spread=0.2):
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        a = rng.uniform(-spread, spread, 6)
        try:
            found.append((a, robot.solve_closure(a)))
        except ClosureError:
            continue
    return found


@pytest.mark.parametrize("cut", [0, 5, 11])
def test_solve_closure_closes_the_loop(paper_knot, cut):
    """Solutions close to 1e-10, checked by the independent PoE chain; actives are kept."""
    robot = lkm_pin.KnotManipulator(paper_knot, active="ABCJKL", cut=cut)
    for a, q in _reachable(robot, 5, seed=cut):
        np.testing.assert_array_equal(q[ACTIVE], a)
        error, _ = poe_reference(paper_knot, q, cut)
        assert np.linalg.norm(error) < CLOSED
        assert np.linalg.norm(robot.closure_error(q)) < CLOSED


def test_solution_does_not_depend_on_the_cut(paper_knot):
    """The same active angles from home give the same closed configuration for any cut."""
    a = np.array([0.1, -0.05, 0.08, 0.02, -0.1, 0.06])
    qs = [lkm_pin.KnotManipulator(paper_knot, cut=c).solve_closure(a) for c in range(12)]
    for q in qs[1:]:
        np.testing.assert_allclose(q, qs[0], atol=1e-9)


def test_solve_reports_iterations_and_singular_value(paper_robot):
    """The result carries the iteration count, the error and sigma_min / sigma_max of J_p."""
    result = closure.solve(
        paper_robot.loop, paper_robot.actuation, [0.1, 0.0, -0.1, 0.05, 0.0, 0.1]
    )
    assert 1 <= result.iterations <= 10
    assert result.error_norm < CLOSED
    report = paper_robot.singularity(result.q)
    s = report.jp_singular_values
    assert result.smallest_singular_value == pytest.approx(s[-1] / s[0], rel=1e-6)


def test_home_is_a_fixed_point(paper_robot):
    """Zero active angles from home need no iteration and return home."""
    result = closure.solve(paper_robot.loop, paper_robot.actuation, np.zeros(6))
    assert result.iterations == 0
    np.testing.assert_array_equal(result.q, np.zeros(12))


def test_unreachable_input_raises_closure_error(paper_robot):
    """Where Newton (branch="any") finds no closed configuration: ClosureError with its numbers."""
    a = np.full(6, np.pi / 2)
    with pytest.raises(ClosureError) as info:
        paper_robot.solve_closure(a, branch="any")
    error = info.value
    assert error.iterations > 0 and error.error_norm > 1.0
    assert np.isfinite(error.smallest_singular_value)
    for text in ("iterations", "closure error", "smallest singular value"):
        assert text in str(error)
    modes = paper_robot.assembly_modes(a)  # and no mode at all, certified
    assert len(modes) == 0 and modes.complete


def test_iteration_budget_is_reported(paper_robot):
    """Running out of iterations is a ClosureError that says so."""
    with pytest.raises(ClosureError, match=r"budget ran out .*after 1 iterations"):
        closure.solve(
            paper_robot.loop,
            paper_robot.actuation,
            [0.2, 0.1, -0.1, 0.1, 0.1, 0.1],
            max_iterations=1,
        )


def test_singular_passive_jacobian_at_solution_raises(paper_knot):
    """Home closes for any active set, but with CFHIKL active J_p is singular there."""
    robot = lkm_pin.KnotManipulator(paper_knot, active="CFHIKL")
    with pytest.raises(ClosureError, match="singular at the solution"):
        robot.solve_closure(np.zeros(6))


@pytest.mark.parametrize("angles", [[0.1] * 5, [0.1] * 7, [0.1, np.nan, 0, 0, 0, 0], "abc"])
def test_bad_active_angles_are_rejected(paper_robot, angles):
    """Active angles of the wrong shape or non-finite are an InputError."""
    with pytest.raises(InputError, match="6 finite angles"):
        paper_robot.solve_closure(angles)


def test_assembly_modes_at_home(paper_knot, paper_robot):
    """At home: 2 modes of 16 complex solutions, home first, each verified independently."""
    modes = paper_robot.assembly_modes(np.zeros(6))
    assert modes.complete and modes.complex_count == 16
    assert len(modes) == 2  # the README's count
    np.testing.assert_allclose(modes[0].q, 0.0, atol=1e-9)
    for i, mode in enumerate(modes):
        np.testing.assert_array_equal(mode.q[ACTIVE], 0.0)
        assert np.linalg.norm(poe_reference(paper_knot, mode.q, 5)[0]) < CLOSED
        for other in modes[i + 1 :]:
            assert np.max(np.abs(closure.wrap_angles(mode.q - other.q))) > 1e-3


def test_track_follows_a_smooth_branch(paper_knot, paper_robot):
    """Tracked configurations all close and consecutive ones stay close (no jumps)."""
    path = np.linspace(0.0, 1.0, 201)[:, None] * (0.5 * TOWARD_SINGULARITY)
    Q = paper_robot.track(path)
    assert Q.shape == (201, 12)
    np.testing.assert_array_equal(Q[:, ACTIVE], path)
    for q in Q[::20]:
        assert np.linalg.norm(poe_reference(paper_knot, q, 5)[0]) < CLOSED
    steps = np.abs(np.diff(Q, axis=0)).max(axis=1)
    assert steps.max() < 20 * np.abs(np.diff(path, axis=0)).max()


def test_track_first_order_matches_joint_rates(paper_robot):
    """Central differences of a tracked path equal joint_rates of the path's derivative (Eq. 10)."""
    direction = 0.5 * TOWARD_SINGULARITY
    h = 1e-4
    path = np.array([(0.4 - h) * direction, 0.4 * direction, (0.4 + h) * direction])
    start = paper_robot.solve_closure(path[0])
    Q = paper_robot.track(path, q_start=start)
    finite = (Q[2] - Q[0]) / (2 * h)
    predicted = paper_robot.joint_rates(direction, Q[1])
    np.testing.assert_allclose(finite, predicted, rtol=0, atol=1e-6 * np.abs(predicted).max())


def test_track_stops_before_the_singularity(paper_robot):
    """Driven into a singularity, tracking stops with the row, sigma and the path so far."""
    path = np.linspace(0.0, 1.0, 401)[:, None] * TOWARD_SINGULARITY
    with pytest.raises(TrackingError) as info:
        # Links KL and GH collide first on this path (test_interference); look past that.
        paper_robot.track(path, check_interference=False)
    error = info.value
    assert 0.8 * 400 < error.step < 0.95 * 400
    assert error.reason is StopReason.SINGULARITY
    assert "singularity: sigma_min / sigma_max of J_p" in str(error)
    assert error.configurations.shape == (error.step, 12)
    last = error.last_configuration
    assert paper_robot.is_closed(last) and paper_robot.is_closed(error.configurations[-1])
    np.testing.assert_array_equal(error.configurations[:, ACTIVE], path[: error.step])
    assert np.abs(last - error.configurations[-1]).max() < 0.1
    s = paper_robot.singularity(last).jp_singular_values
    assert s[-1] / s[0] == pytest.approx(error.smallest_singular_value, rel=1e-6)
    assert s[-1] / s[0] >= DEFAULT_SETTINGS.track_singular_tolerance
    # Nearer the singularity than anywhere earlier on the path.
    earlier = paper_robot.singularity(error.configurations[error.step // 2]).jp_singular_values
    assert s[-1] / s[0] < 0.1 * earlier[-1] / earlier[0]


def test_track_keeps_the_assembly_mode(paper_robot):
    """Tracking from the second mode at home stays on that mode's branch."""
    modes = paper_robot.assembly_modes(np.zeros(6))
    second = modes[1].q
    path = np.linspace(0.0, 1.0, 101)[:, None] * np.array([0.05, 0.0, 0.0, 0.0, 0.0, -0.05])
    Q_home = paper_robot.track(path)
    Q_second = paper_robot.track(path, q_start=second)
    assert np.abs(closure.wrap_angles(Q_second - Q_home)).max(axis=1).min() > 1.0
    assert np.abs(closure.wrap_angles(Q_second[-1] - second)).max() < 0.5


@pytest.mark.parametrize("rows", [2, 26, 61])
def test_track_reports_progress_after_each_row(paper_robot, rows):
    """The progress callback sees rows 1..T-1 in order, each with the total T-1."""
    path = np.linspace(0.0, 1.0, rows)[:, None] * np.array([0.05, 0.0, 0.0, 0.0, 0.0, -0.05])
    seen = []
    paper_robot.track(path, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(t, rows - 1) for t in range(1, rows)]


def test_track_progress_stops_at_the_last_row_reached(paper_robot):
    """When tracking stops, progress has been reported up to the last row tracked."""
    path = np.linspace(0.0, 1.0, 401)[:, None] * TOWARD_SINGULARITY
    seen = []
    with pytest.raises(TrackingError) as info:
        paper_robot.track(
            path, check_interference=False, progress=lambda done, total: seen.append(done)
        )
    assert seen == list(range(1, info.value.step))


def test_track_rejects_bad_starts(paper_robot):
    """A q_start whose actives differ from the first row, or that is not closed, is refused."""
    path = np.zeros((3, 6))
    path[:, 0] = [0.1, 0.15, 0.2]
    with pytest.raises(InputError, match="first row"):
        paper_robot.track(path)
    with pytest.raises(InputError, match="closed configuration"):
        q = np.zeros(12)
        q[3] = 0.3
        paper_robot.track(np.zeros((3, 6)), q_start=q)
    with pytest.raises(InputError, match=r"\(T, 6\) array"):
        paper_robot.track(np.zeros((3, 5)))


def test_singularity_report_at_home(paper_robot):
    """The report's numbers equal an independent SVD of Eq. 7 and det J_p = -2 b^2 (b - c)."""
    report = paper_robot.singularity()
    J = paper_jacobian(150, 100, 50)
    J[3:] /= 150.0
    np.testing.assert_allclose(
        report.jp_singular_values, np.linalg.svd(J[:, PASSIVE], compute_uv=False), rtol=1e-12
    )
    np.testing.assert_allclose(
        report.loop_singular_values, np.linalg.svd(J, compute_uv=False), rtol=1e-12
    )
    assert report.jp_determinant == pytest.approx(-2 * 100**2 * (100 - 50), rel=1e-12)
    s = report.jp_singular_values
    assert np.all(np.diff(s) <= 0)
    assert report.condition == pytest.approx(s[0] / s[-1])
    assert not report.jp_singular and report.loop_rank == 6


def test_singularity_report_flags_a_singular_set(paper_knot):
    """With CFHIKL active, the report shows a singular J_p and an infinite-ish condition."""
    report = lkm_pin.KnotManipulator(paper_knot, active="CFHIKL").singularity()
    assert report.jp_singular
    assert report.condition > 1e12
    assert report.jp_determinant == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("rows", [2, 21, 401])
def test_singularity_stops_are_called_so_however_coarse_the_path(paper_robot, rows):
    """Whether the monitor or the corrector meets the fold first, the stop is a singularity."""
    path = np.linspace(0.0, 1.0, rows)[:, None] * TOWARD_SINGULARITY
    with pytest.raises(TrackingError) as info:
        paper_robot.track(path, check_interference=False)
    assert info.value.reason is StopReason.SINGULARITY
    s = paper_robot.singularity(info.value.last_configuration).jp_singular_values
    assert s[-1] / s[0] < DEFAULT_SETTINGS.near_singular * DEFAULT_SETTINGS.track_singular_tolerance


def test_assembly_modes_use_the_limit_range_beyond_pi(paper_knot):
    """With limits (-2.5, 3.5) the flipped mode is returned with D, F, I = +pi, within limits."""
    robot = lkm_pin.KnotManipulator(paper_knot, joint_limits=(-2.5, 3.5))
    modes = robot.assembly_modes(np.zeros(6))
    assert len(modes) == 2
    flipped = modes[1].q
    assert flipped[3] == pytest.approx(np.pi) and flipped[5] == pytest.approx(np.pi)
    assert robot.is_closed(flipped) and not robot.limit_violations(flipped)


@pytest.mark.parametrize("angles", [[0.1] * 5, [0.1, np.inf, 0, 0, 0, 0], "abc", None])
def test_bad_mode_actives_are_rejected(paper_robot, angles):
    """The actives of an enumeration are six finite angles, or an InputError."""
    with pytest.raises(InputError, match="6 finite angles"):
        paper_robot.assembly_modes(angles)


def test_track_accepts_a_start_closed_to_the_closure_tolerance(paper_robot):
    """A start rounded to 9 decimals (closed to CLOSURE_TOLERANCE) is accepted."""
    q = np.round(paper_robot.solve_closure([0.05, 0, 0, 0, 0, -0.05]), 9)
    assert paper_robot.is_closed(q)
    path = np.tile(q[ACTIVE], (5, 1))  # stay at q
    assert paper_robot.track(path, q_start=q).shape == (5, 12)

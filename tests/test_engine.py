"""The compiled engine: named settings, typed outcomes, the oracle, ties, threads, memory."""

from __future__ import annotations

import gc
import math
import resource
import threading

import numpy as np
import pinocchio as pin
import pytest

import lkm_pin
from lkm_pin import engine as eng
from lkm_pin.analysis import closure
from lkm_pin.knots import catalog
from oracle import Oracle
from reference import stick_distances

#: Agreement of the engine's solutions with the reference Newton solve [rad]
#: (both converge to 1e-10 or better on the same well-conditioned branch).
ORACLE_AGREEMENT = 1e-8


@pytest.fixture(scope="module")
def robot() -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")


@pytest.fixture(scope="module")
def oracle(robot) -> Oracle:
    return Oracle(robot)


def test_settings_are_named_fields_with_the_documented_defaults():
    """Settings read back by name; the defaults are those the docs state."""
    s = eng.Settings()
    assert s.tolerance == 1e-10
    assert s.max_iterations == 60
    assert s.track_singular_tolerance == 1e-4
    assert s.max_joint_step == 0.1
    assert s.tie_tolerance == 1e-12
    s.max_iterations = 3
    assert s.max_iterations == 3 and eng.Settings().max_iterations == 60


def test_a_changed_setting_changes_the_engine(robot):
    """An engine built with max_iterations = 1 runs out of budget where the default converges."""
    tight = eng.Settings()
    tight.max_iterations = 1
    engine = eng.build_engine(robot.loop, robot.actuation, tight)
    active = np.array([0.15, -0.1, 0.1, 0.05, -0.12, 0.08])
    result = engine.solve(active, None, tight.max_iterations)
    assert result.status == eng.SolveStatus.BUDGET and not result.converged
    default = eng.build_engine(robot.loop, robot.actuation).solve(active, None, 60)
    assert default.status == eng.SolveStatus.CONVERGED


@pytest.mark.parametrize("cut", list("ABCDEFGHIJKL"))
def test_engine_error_is_pinocchios_constraint_error(cut, rng):
    """The engine's closure error equals FrameAnchorConstraintModel.calc's, for every cut."""
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL", cut=cut)
    ref = Oracle(robot)
    for _ in range(5):
        q = rng.uniform(-0.5, 0.5, 12)
        expected = ref.residual(q)
        e = robot.closure_error(q)  # (angular; linear)
        assert np.allclose(np.concatenate((e[3:], e[:3])), expected, rtol=0, atol=1e-12 * 150)


def test_solve_agrees_with_the_reference_newton(robot, oracle, rng):
    """Within +-0.2 rad, every input the oracle closes the engine closes, to the same angles."""
    compared = 0
    for _ in range(40):
        active = rng.uniform(-0.2, 0.2, 6)
        try:
            reference = oracle.solve(active, oracle.start(active))  # its own Newton and start
        except RuntimeError:
            continue  # the plain reference misses some that the engine's better start closes
        result = closure.solve(robot.loop, robot.actuation, active)
        assert np.abs(result.q - reference).max() < ORACLE_AGREEMENT
        assert oracle.normalised(oracle.residual(result.q)) < 1e-10
        compared += 1
    assert compared >= 30


def test_track_agrees_with_the_reference_tracker(robot, oracle):
    """The demonstration loop tracked by the engine matches row-by-row reference solves."""
    path = robot.demo_path(120)
    Q = robot.track(path)
    reference = oracle.track(path)
    assert np.abs(Q - reference).max() < ORACLE_AGREEMENT


@pytest.mark.parametrize("turns", [1, -3, 1000, 10**6])
def test_wrapped_active_angles_give_the_same_pose(robot, oracle, turns):
    """Newton from home: actives moved by whole turns close to the same pose (error checked).

    The default branch solve tracks the line to the angles as given instead
    (tests/test_branch_solve.py).
    """
    active = np.array([0.1, 0.0, -0.1, 0.05, 0.0, 0.1])
    base = robot.solve_closure(active, branch="any")
    q = robot.solve_closure(active + 2 * math.pi * turns, branch="any")
    assert oracle.normalised(oracle.residual(q)) < 1e-10
    assert np.allclose(q[robot.active_columns], active + 2 * math.pi * turns, rtol=0, atol=0)
    moved = closure.wrap_angles(q[robot.passive_columns] - base[robot.passive_columns])
    assert np.abs(moved).max() < 1e-7  # the same passive pose (rounding of 2 pi k grows with k)


@pytest.mark.parametrize("value", [1e6, 1e9, 1e12, -1e15])
def test_huge_active_angles_close_or_raise(robot, oracle, value):
    """Huge actives either close (checked independently on the result) or raise ClosureError."""
    try:
        q = robot.solve_closure(np.full(6, value))
    except lkm_pin.ClosureError:
        return
    assert np.isfinite(q).all()
    assert np.linalg.norm(oracle.residual(q)) < 1e-10


def test_batched_solve_matches_single_solves(robot, rng):
    """A (k, 6) batch gives the configurations of k single solves (within solver tolerance)."""
    A = rng.uniform(-0.15, 0.15, (50, 6))
    Q = robot.solve_closure(A)
    assert Q.shape == (50, 12)
    for a, q in zip(A, Q, strict=True):
        assert np.abs(robot.solve_closure(a) - q).max() < 1e-12


def test_batched_solve_reports_rows_without_solution(robot):
    """A batch with unreachable rows raises, naming them, and keeps the others."""
    A = np.zeros((3, 6))
    A[1] = np.pi / 2  # no closed configuration is found from home for these actives
    with pytest.raises(lkm_pin.ClosureError) as info:
        robot.solve_closure(A)
    assert "1 of 3 rows" in str(info.value) and "row 1" in str(info.value)
    Q = info.value.configuration
    assert np.isnan(Q[1]).all()
    assert np.abs(Q[[0, 2]]).max() < 1e-12


def test_batched_rates_and_twists_match_single_calls(robot, rng):
    """(k, 12) configurations and (k, 6) rates give the rates and twists of single calls."""
    Q = robot.track(robot.demo_path(30))
    R = rng.normal(size=(30, 6))
    rates = robot.joint_rates(R, Q)
    twists = robot.end_effector_twists(R, Q)
    for t in range(30):
        assert np.allclose(rates[t], robot.joint_rates(R[t], Q[t]), rtol=1e-12, atol=1e-12)
        assert np.allclose(twists[t], robot.end_effector_twist(R[t], Q[t]).vector, atol=1e-9)


def test_tracking_stop_is_typed(robot):
    """A stop carries a StopReason member and the engine's cause in words."""
    path = robot.line_path([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], 200)
    with pytest.raises(lkm_pin.TrackingError) as info:
        robot.track(path)
    error = info.value
    assert error.reason is lkm_pin.StopReason.INTERFERENCE
    assert error.links == ("GH", "KL")
    assert error.detail.startswith("links GH and KL would touch")
    with pytest.raises(lkm_pin.TrackingError) as free:
        robot.track(path, check_interference=False)
    assert free.value.reason is lkm_pin.StopReason.SINGULARITY


def test_clearance_ties_are_decided_by_pair_order(robot):
    """At home several pairs are equally close; the reported pair is the first of them in order."""
    d = stick_distances(robot, np.zeros(12))  # independent segment distances, axis to axis
    capsule = {pair: dist - 2 * robot.link_radius for pair, dist in d.items()}
    smallest = min(capsule.values())
    tie = eng.DEFAULT_SETTINGS.tie_tolerance * robot.knot.scale
    tied = sorted(pair for pair, dist in capsule.items() if dist <= smallest + tie + 1e-9)
    assert len(tied) > 1  # the lattice's symmetry makes a real tie here
    c = robot.clearance()
    assert c.links == tied[0]
    assert c.distance == pytest.approx(smallest, abs=1e-9)


def test_interference_stop_names_the_canonical_pair(robot):
    """An interference stop among pairs tied within tie_tolerance names the first in pair order."""
    path = robot.line_path([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], 200)
    settings = eng.Settings()
    settings.tie_tolerance = 0.2  # x L = 30: the closest pairs at the stop are all tied
    engine = eng.build_engine(robot.loop, robot.actuation, settings)
    result = eng.new_tracker(engine, np.zeros(12), True).run(path, 1, 200)
    assert result.reason == eng.EngineStop.INTERFERENCE
    d = stick_distances(robot, result.last_configuration)  # independent segment distances
    capsule = {pair: dist - 2 * robot.link_radius for pair, dist in d.items()}
    smallest = min(capsule.values())
    tied = sorted(p for p, dist in capsule.items() if dist <= smallest + 0.2 * robot.knot.scale)
    assert len(tied) > 1
    c = result.clearance
    assert (c.link1, c.link2) == tied[0]
    with pytest.raises(lkm_pin.TrackingError) as info:  # the default tolerance: no tie here
        robot.track(path)
    last = info.value.last_configuration
    d = stick_distances(robot, last)
    closest = min(d, key=d.get)
    assert info.value.links == tuple(robot.knot.link_name(k) for k in closest)


def test_one_manipulator_is_safe_from_four_threads(robot, rng):
    """Rates, twists, clearances and solves from 4 threads equal the serial results."""
    Q = robot.track(robot.demo_path(40))
    R = rng.normal(size=(40, 6))
    A = Q[:, robot.active_columns]

    def work(t: int) -> tuple:
        return (
            robot.joint_rates(R[t], Q[t]),
            robot.end_effector_twist(R[t], Q[t]).vector,
            robot.clearance(Q[t]).distance,
            robot.solve_closure(A[t], Q[t]),
            robot.track(np.linspace(A[t], A[(t + 1) % 40], 4), Q[t])[-1],
        )

    serial = [work(t) for t in range(40)]
    results: dict[int, list] = {}

    def run(worker: int) -> None:
        results[worker] = [work(t) for _ in range(5) for t in range(40)]

    threads = [threading.Thread(target=run, args=(w,)) for w in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for worker in range(4):
        for k, got in enumerate(results[worker]):
            want = serial[k % 40]
            for a, b in zip(got, want, strict=True):
                assert np.allclose(a, b, rtol=1e-13, atol=1e-13)


def _rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() // 1024


def test_tracking_with_interference_does_not_grow_memory(robot):
    """5000 tracks with interference checks leave the resident memory within 4 MiB."""
    path = robot.line_path([0.05, -0.03, 0.04, 0.02, -0.05, 0.03], 8)
    for _ in range(200):  # warm-up: caches and allocator pools
        robot.track(path)
    gc.collect()
    before = _rss_kib()
    for _ in range(5000):
        robot.track(path)
    gc.collect()
    assert _rss_kib() - before < 4096


@pytest.mark.parametrize("name", ["figure_eight", "trefoil_48"])
def test_other_knots_solve_and_track_against_the_oracle(name):
    """On other catalogue knots the engine's tracked path matches the reference tracker."""
    robot = lkm_pin.KnotManipulator(catalog.get(name))
    path = robot.demo_path(60) * 0.05
    try:
        Q = robot.track(path)
    except lkm_pin.TrackingError as error:
        Q = error.configurations
        path = path[: len(Q)]
    assert len(Q) > 5
    reference = Oracle(robot).track(path)
    assert np.abs(Q - reference).max() < ORACLE_AGREEMENT


def test_engine_refuses_malformed_input_with_value_errors(robot):
    """Wrong sizes reach the engine only as ValueErrors, never as crashes."""
    engine = eng.engine_for(robot.loop, robot.actuation)
    with pytest.raises(ValueError):
        engine.closure_norm(np.zeros(5))
    with pytest.raises(ValueError):
        engine.joint_rates(np.zeros(12), np.zeros(4))
    with pytest.raises(ValueError):
        engine.solve_batch(np.zeros((3, 5)), 60)
    assert pin.__version__ == eng.BUILT_AGAINST

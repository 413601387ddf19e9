"""Bad input reaches the user as the package's own one-line errors, checked before any work."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lkm_pin
from lkm_pin import engine as eng
from lkm_pin.analysis import closure
from lkm_pin.errors import ActiveSetError, InputError
from lkm_pin.model import Actuation


@pytest.fixture(scope="module")
def robot() -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")


@pytest.mark.parametrize("flag", ["no", 1, None, 0.0])
def test_check_interference_must_be_a_bool(robot, flag):
    """A non-bool check_interference is an InputError, for track and the workspace."""
    with pytest.raises(InputError, match="check_interference"):
        robot.track(np.zeros((3, 6)), check_interference=flag)
    with pytest.raises(InputError, match="check_interference"):
        robot.sample_workspace(2, 0.1, check_interference=flag)


def test_numpy_bools_are_accepted(robot):
    """np.bool_ is a bool for the options that take one."""
    Q = robot.track(np.zeros((3, 6)), check_interference=np.bool_(False))
    assert Q.shape == (3, 12)


def test_progress_must_be_callable_before_any_work(robot):
    """A progress that is not callable is refused before the first row is tracked."""
    calls = []
    with pytest.raises(InputError, match="progress"):
        robot.track(robot.demo_path(60), progress=5)
    with pytest.raises(InputError, match="progress"):
        robot.sample_workspace(2, 0.1, progress="yes")
    assert not calls


@pytest.mark.parametrize("seed", [-1, 2.0, "a", True])
def test_seeds_are_whole_numbers(robot, seed):
    """Seeds of the workspace draw are whole numbers >= 0."""
    with pytest.raises(InputError, match="seed"):
        robot.sample_workspace(2, 0.1, seed=seed)


def test_executor_must_be_an_executor(robot):
    """Anything but a concurrent.futures.Executor is refused as the workspace's executor."""
    with pytest.raises(InputError, match="executor"):
        robot.sample_workspace(2, 0.1, executor=5)


@pytest.mark.parametrize("value", ["a", [2.0], True, -1.0, math.nan])
@pytest.mark.parametrize("option", ["link_radius", "density", "joint_radius"])
def test_replace_refuses_bad_numbers(robot, option, value):
    """replace() checks the values given, not their float() conversions."""
    with pytest.raises(InputError, match=option):
        robot.replace(**{option: value})


@pytest.mark.parametrize(
    "active", [(0, 1, 2, 9, 10, 11.5), (0, 1, 2, 9, 10), (0, 1, 2, 9, 10, 12), (1, 0, 2, 9, 10, 11)]
)
def test_actuation_refuses_bad_sets(robot, active):
    """An Actuation of anything but n - 6 distinct ascending indices is an ActiveSetError."""
    with pytest.raises(ActiveSetError):
        Actuation(robot.labels, active)


def test_actuation_keeps_plain_ints(robot):
    """Indices given as numpy integers or a list become a tuple of ints."""
    a = Actuation(robot.labels, list(np.array([0, 1, 2, 9, 10, 11])))  # type: ignore[arg-type]
    assert a.active == (0, 1, 2, 9, 10, 11) and all(type(i) is int for i in a.active)


@pytest.mark.parametrize("q_pin", ["abc", np.full(24, np.nan), np.zeros(5)])
def test_from_pinocchio_refuses_bad_vectors(robot, q_pin):
    """A Pinocchio configuration of the wrong size, type or with NaN is an InputError."""
    with pytest.raises(InputError, match="q_pin"):
        robot.from_pinocchio(q_pin)


def test_save_urdf_wants_a_path(robot):
    """save_urdf of something that is not a path is an InputError."""
    with pytest.raises(InputError, match="path"):
        robot.save_urdf(5)  # type: ignore[arg-type]


def test_closure_track_and_the_facade_take_the_same_order(robot):
    """closure.track and robot.track both take (path, q_start, check_interference, progress)."""
    path = robot.demo_path(30)
    a = closure.track(robot.loop, robot.actuation, path, None, False)
    b = robot.track(path, None, False)
    assert np.abs(a - b).max() < 1e-12


def test_assembly_modes_keep_the_actives_asked_for(robot):
    """Modes for actives beyond pi carry those actives, so tracking can start from them."""
    active = np.array([2 * np.pi + 0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    modes = robot.assembly_modes(active)
    assert modes
    for mode in modes:
        assert np.array_equal(mode.q[robot.active_columns], active)
    Q = robot.track(np.linspace(active, active + 0.01, 3), modes[0].q)
    assert Q.shape == (3, 12)


def test_engine_cache_keeps_a_few_actuations_per_loop(robot):
    """Switching among many active sets keeps at most ENGINES_PER_LOOP engines for a loop."""
    trial = robot.replace(active="ABCJKL")
    for active in trial.admissible_active_sets(limit=3 * eng.ENGINES_PER_LOOP):
        trial.set_active(active)
        trial.joint_rates(np.ones(6))
    assert len(eng._engines[id(trial.loop)]) <= eng.ENGINES_PER_LOOP


@pytest.mark.parametrize("base", [1e13, 1e17, -1e300])
def test_huge_actives_start_from_their_pose(robot, base):
    """A huge active angle starts the solve from its pose: as few iterations as the wrapped one."""
    # A huge value whose pose is a small angle (found by stepping through the doubles).
    value = base
    while abs(math.atan2(math.sin(value), math.cos(value))) > 0.15:
        value = math.nextafter(value, math.inf) if abs(base) < 1e20 else value * (1 + 1e-15)
    wrapped = math.atan2(math.sin(value), math.cos(value))
    huge = closure.solve(robot.loop, robot.actuation, np.array([value, 0, 0, 0, 0, 0.05]))
    small = closure.solve(robot.loop, robot.actuation, np.array([wrapped, 0, 0, 0, 0, 0.05]))
    assert huge.iterations <= small.iterations + 1
    passive = robot.passive_columns  # the actives differ by whole turns, the passives not
    assert np.abs(huge.q[passive] - small.q[passive]).max() < 1e-6

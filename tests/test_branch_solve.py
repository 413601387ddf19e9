"""The branch solve: solve_closure gives the configuration tracking the line of actives reaches.

Expected configurations come from the tracker run on its own
(``robot.track(robot.line_path(target))``, 200 rows), never from the solve.
"""

from __future__ import annotations

import numpy as np
import pytest

import lkm_pin
from lkm_pin.analysis import closure
from lkm_pin.cli import main
from lkm_pin.errors import BranchError, ClosureError, InputError, StopReason, TrackingError
from reference import poe_reference

#: Two configurations are the same when every angle agrees to this after wrapping [rad].
SAME = 1e-8
#: A direction of active motion from home that runs into a singularity near 0.87
#: of it, and whose links GH and KL would touch at 0.6 of it (test_closure, test_interference).
TOWARD_SINGULARITY = np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])


def _tracked(robot, target, q_start=None, check_interference=False):
    """The end of the tracked line from q_start's actives (home) to target, or the stop."""
    start = None if q_start is None else q_start[robot.active_columns]
    try:
        path = robot.line_path(target, start=start)
        return robot.track(path, q_start, check_interference=check_interference)[-1]
    except TrackingError as exc:
        return exc


def _differ(q, p):
    return float(np.abs(closure.wrap_angles(np.asarray(q) - np.asarray(p))).max())


def test_every_tracked_input_within_half_a_radian_is_solved_onto_the_same_configuration(
    paper_robot,
):
    """1000 seeded inputs within +-0.5 rad: the tracked configuration where tracking reaches."""
    inputs = np.random.default_rng(12).uniform(-0.5, 0.5, (1000, 6))
    reached = stopped = continued = 0
    for a in inputs:
        expected = _tracked(paper_robot, a)
        if isinstance(expected, TrackingError):
            with pytest.raises(BranchError) as info:
                paper_robot.solve_closure(a)
            error = info.value
            assert error.stop is not None and f"{error.stop.value}: " in str(error)
            assert f"s = {error.fraction:.4g} of it" in str(error)
            assert 0.0 <= error.fraction < 1.0 and error.fraction <= expected.step / 199 + 0.05
            assert len(str(error).splitlines()) == 1
            stopped += 1
            continue
        result = closure.solve_branch(paper_robot.loop, paper_robot.actuation, a)
        assert _differ(result.q, expected) < SAME
        np.testing.assert_array_equal(result.q[paper_robot.active_columns], a)
        assert np.linalg.norm(paper_robot.closure_error(result.q)) < 1e-10
        reached += 1
        continued += result.method == "continuation"
    assert reached > 900 and stopped > 20  # both kinds are exercised (947 and 53 here)
    assert continued > 300  # Newton alone lands elsewhere, or fails, for many of them


def test_the_fast_path_answers_95_percent_within_0_2_rad(paper_robot):
    """Within +-0.2 rad Newton answers at least 95 % of 1000 inputs (every 10th compared)."""
    inputs = np.random.default_rng(20).uniform(-0.2, 0.2, (1000, 6))
    methods = []
    for a in inputs:
        result = closure.solve_branch(paper_robot.loop, paper_robot.actuation, a)
        methods.append(result.method)
        if len(methods) % 10 == 0:
            expected = _tracked(paper_robot, a)
            assert not isinstance(expected, TrackingError)
            assert _differ(result.q, expected) < SAME
    assert methods.count("newton") >= 950


def test_a_batch_is_each_row_on_the_branch_of_home(paper_robot):
    """A (k, 6) batch equals the single solves, with NaN rows and a count for the others."""
    A = np.random.default_rng(12).uniform(-0.5, 0.5, (200, 6))
    singles, failed = [], []
    for t, a in enumerate(A):
        try:
            singles.append(paper_robot.solve_closure(a))
        except BranchError:
            singles.append(np.full(12, np.nan))
            failed.append(t)
    assert failed
    with pytest.raises(ClosureError) as info:
        paper_robot.solve_closure(A)
    message = str(info.value)
    assert f"{len(failed)} of 200 rows" in message and f"row {failed[0]}: " in message
    Q = info.value.configuration
    np.testing.assert_array_equal(np.isnan(Q).all(axis=1), np.isnan(singles).all(axis=1))
    ok = ~np.isnan(Q).all(axis=1)
    assert np.abs(Q[ok] - np.asarray(singles)[ok]).max() < 1e-12
    np.testing.assert_array_equal(paper_robot.solve_closure(A[ok][:20]), Q[ok][:20])


@pytest.fixture(scope="module")
def other_mode(paper_robot):
    """Home's second assembly mode."""
    modes = paper_robot.assembly_modes(np.zeros(6))
    far = max(modes, key=lambda m: float(np.abs(m.q).max()))
    readme = np.zeros(12)
    readme[paper_robot.passive_columns] = [np.pi, 2.2143, -np.pi, -np.pi, -2.2143, np.pi]
    assert _differ(far.q, readme) < 1e-3  # the README's second mode
    return far.q


def test_a_guess_on_the_other_mode_stays_on_its_branch(paper_robot, other_mode):
    """From the other mode the answer is the one tracking from it reaches, not home's branch."""
    inputs = np.random.default_rng(5).uniform(-0.3, 0.3, (20, 6))
    methods = set()
    for a in inputs:
        expected = _tracked(paper_robot, a, other_mode)
        if isinstance(expected, TrackingError):
            with pytest.raises(BranchError, match="on the branch of the guess"):
                paper_robot.solve_closure(a, other_mode)
            continue
        result = closure.solve_branch(paper_robot.loop, paper_robot.actuation, a, other_mode)
        methods.add(result.method)
        assert _differ(result.q, expected) < SAME
        assert _differ(result.q, paper_robot.solve_closure(a)) > 1.0  # not home's branch
    assert methods == {"newton", "continuation"}
    Q = paper_robot.solve_closure(inputs[:5], other_mode)  # a batch from the guess
    for a, q in zip(inputs[:5], Q, strict=True):
        assert np.abs(q - paper_robot.solve_closure(a, other_mode)).max() < 1e-12


def test_a_guess_that_is_not_closed_is_closed_first(paper_robot, other_mode):
    """A guess off the closure is closed by Newton at its own actives; its branch is then used."""
    off = other_mode + 1e-3 * np.sin(np.arange(12.0))
    assert np.linalg.norm(paper_robot.closure_error(off)) > 1e-3
    own = off[paper_robot.active_columns]
    closed = closure.solve(paper_robot.loop, paper_robot.actuation, own, off).q
    target = own + np.array([0.1, -0.05, 0.08, 0.02, -0.1, 0.06])
    expected = _tracked(paper_robot, target, closed)
    assert _differ(paper_robot.solve_closure(target, off), expected) < SAME
    with pytest.raises(ClosureError, match="q_guess is not closed"):
        paper_robot.solve_closure(target, np.full(12, 1.5))


def test_the_line_is_the_angles_as_given_not_wrapped(paper_robot):
    """The line from 0 to 4 rad ends where tracking it ends, whole turns away from 4 - 2 pi's."""
    a = np.array([4.0, 0, 0, 0, 0, 0])
    q = paper_robot.solve_closure(a)
    assert np.abs(q - _tracked(paper_robot, a)).max() < SAME  # unwrapped: the same angles
    wrapped = paper_robot.solve_closure(a - [2 * np.pi, 0, 0, 0, 0, 0])
    assert np.abs(q - wrapped).max() > 6.0  # F has turned once more on the longer line
    assert _differ(q, wrapped) < SAME
    assert np.linalg.norm(poe_reference(paper_robot.knot, q, 5)[0]) < 1e-10


def test_a_singularity_on_the_line_is_named_with_its_place_and_sigma(paper_robot):
    """The line into a singularity raises where tracking stops, with sigma_min there."""
    expected = _tracked(paper_robot, TOWARD_SINGULARITY)
    assert isinstance(expected, TrackingError) and expected.reason is StopReason.SINGULARITY
    with pytest.raises(BranchError) as info:
        paper_robot.solve_closure(TOWARD_SINGULARITY)
    error = info.value
    assert error.stop is StopReason.SINGULARITY
    assert error.fraction == pytest.approx(expected.step / 199, abs=0.01)  # 0.87
    assert error.smallest_singular_value < 1e-3
    assert "stops at s = 0.8" in str(error) and "smallest singular value of J_p there" in str(error)
    assert np.linalg.norm(paper_robot.closure_error(error.configuration)) < 1e-8
    assert isinstance(error, ClosureError)  # callers of the old solve still catch it


def test_interference_is_checked_only_when_asked(paper_robot):
    """With check_interference the same line stops at 0.6, before links GH and KL touch."""
    with pytest.raises(BranchError) as info:
        paper_robot.solve_closure(TOWARD_SINGULARITY, check_interference=True)
    error = info.value
    expected = _tracked(paper_robot, TOWARD_SINGULARITY, check_interference=True)
    assert error.stop is StopReason.INTERFERENCE and set(error.links) == set(expected.links)
    assert error.fraction == pytest.approx(expected.step / 199, abs=0.01)
    assert "would touch" in str(error)
    a = 0.5 * TOWARD_SINGULARITY  # far from both: answered, always by continuation
    result = closure.solve_branch(
        paper_robot.loop, paper_robot.actuation, a, check_interference=True
    )
    assert result.method == "continuation"
    assert _differ(result.q, paper_robot.solve_closure(a)) < SAME


def test_the_start_and_long_lines(paper_robot):
    """The guess's own actives give the guess; lines beyond 100 rad are refused, not tracked."""
    q0 = paper_robot.solve_closure([0.1, 0, 0, 0, 0, -0.1])
    result = closure.solve_branch(
        paper_robot.loop, paper_robot.actuation, q0[[0, 1, 2, 9, 10, 11]], q0
    )
    assert result.iterations == 0 and np.array_equal(result.q, q0)
    with pytest.raises(BranchError, match="1e\\+06 rad long") as info:
        paper_robot.solve_closure(np.full(6, 1e6))
    assert info.value.stop is None
    singular = lkm_pin.KnotManipulator(paper_robot.knot, active="CFHIKL")
    with pytest.raises(BranchError, match="singular at home"):
        singular.solve_closure(np.full(6, 0.1))
    with pytest.raises(InputError, match="branch"):
        paper_robot.solve_closure(np.zeros(6), branch="nearest")


def test_branch_any_is_newtons_nearest_solution(paper_robot):
    """branch='any' gives solve()'s configuration, which can be on another branch."""
    inputs = np.random.default_rng(12).uniform(-0.5, 0.5, (150, 6))
    elsewhere = 0
    for a in inputs:
        try:
            q = paper_robot.solve_closure(a, branch="any")
        except ClosureError:
            continue
        np.testing.assert_array_equal(
            q, closure.solve(paper_robot.loop, paper_robot.actuation, a).q
        )
        expected = _tracked(paper_robot, a)
        elsewhere += isinstance(expected, TrackingError) or _differ(q, expected) > 1e-3
    assert elsewhere > 5  # why the default is the branch


def test_cli_solve_says_how_it_was_found(capsys):
    """Lkm solve names the branch and whether continuation was needed; a stop is exit 3."""
    assert main(["solve", "0.1", "0", "-0.1", "0.05", "0", "0.1"]) == 0
    assert "Newton's answer, checked" in capsys.readouterr().out
    assert main(["solve", "4", "0", "0", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert "continuation was needed" in out and "F=+5.95" in out
    assert main(["solve", "4", "0", "0", "0", "0", "0", "--branch", "any"]) == 0
    assert "nearest solution" in capsys.readouterr().out
    assert main(["solve", *map(str, TOWARD_SINGULARITY)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("lkm solve: loop closure failed: no closed")
    assert "singularity" in err[0]

"""The compiled kernels against the Python implementation, call by call.

The Python implementation of :mod:`lkm_pin.closure` is the reference: every
result of the compiled solve and tracker must equal it (same iterations,
same stops, same messages, configurations to rounding), and the kernel's
own model must give the Python model's closure error and derivative.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import kernel_required

import lkm_pin
from lkm_pin import closure, kernel
from lkm_pin.errors import ClosureError, TrackingError
from lkm_pin.knots import catalog


@pytest.fixture(autouse=True)
def _compiled(monkeypatch):
    if not kernel.enabled():
        reason = f"compiled kernels unavailable: {kernel.unavailable_reason()}"
        if kernel_required():
            pytest.fail(reason)
        pytest.skip(reason)


def on(robot, use, call):
    """call() with the kernels on (use=True) or off; its result or the error it raised."""
    saved = kernel.use
    kernel.use = use
    try:
        return call()
    except lkm_pin.LKMError as error:
        return error
    finally:
        kernel.use = saved


def same_outcome(a, b, atol=1e-12):
    if isinstance(a, Exception) or isinstance(b, Exception):
        assert type(a) is type(b), (a, b)
        if isinstance(a, ClosureError):
            # The same reason; the error and sigma where a failed iteration
            # stopped may differ by rounding.
            assert str(a).split(" (after")[0] == str(b).split(" (after")[0]
            return
        assert str(a).split(";")[0] == str(b).split(";")[0]
        if isinstance(a, TrackingError):
            assert (a.step, a.links) == (b.step, b.links)
            np.testing.assert_allclose(a.configurations, b.configurations, rtol=0, atol=atol)
            np.testing.assert_allclose(a.last_configuration, b.last_configuration, atol=1e-9)
            assert a.smallest_singular_value == pytest.approx(b.smallest_singular_value, rel=1e-6)
        return
    np.testing.assert_allclose(a, b, rtol=0, atol=atol)


ROBOTS = {
    "trefoil": lambda: lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL"),
    "limited, cut at A, link 3 fixed": lambda: lkm_pin.KnotManipulator(
        lkm_pin.trefoil(), active="ABCJKL", cut="A", fixed_link=3, joint_limits=(-0.6, 0.6)
    ),
    "figure-eight": lambda: lkm_pin.KnotManipulator(catalog.get("figure_eight")),
}


@pytest.mark.parametrize("name", ROBOTS)
def test_kernel_model_gives_the_python_closure_error_and_derivative(name, rng):
    robot = ROBOTS[name]()
    problem = closure.closure_problem(robot)
    compiled = problem.compiled()
    for _ in range(20):
        q_pin = robot.to_pinocchio(rng.uniform(-np.pi, np.pi, robot.n))
        error, derivative = compiled.evaluate(q_pin)
        pin.computeJointJacobians(robot.model, robot.data, q_pin)
        robot.constraint_model.calc(robot.model, robot.data, robot.constraint_data)
        expected = np.asarray(robot.constraint_data.constraint_position_error)
        scale = robot.knot.scale
        np.testing.assert_allclose(error, expected, rtol=0, atol=1e-12 * scale)
        jc = robot.constraint_model.jacobian(robot.model, robot.data, robot.constraint_data)
        de = pin.Jlog6(robot.constraint_data.c1Mc2.inverse()) @ jc
        np.testing.assert_allclose(derivative, de, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_solve_equals_the_python_solve(name, rng):
    robot = ROBOTS[name]()
    na = robot.n - 6
    for scale in (0.05, 0.2, 0.6, 2.0):
        for _ in range(8):
            a = rng.uniform(-scale, scale, na)
            guess = np.zeros(robot.n)
            guess[robot.passive_columns] = rng.uniform(-0.3, 0.3, 6)
            for q_guess in (None, guess):
                ours = on(robot, True, lambda a=a, g=q_guess: closure.solve(robot, a, g))
                ref = on(robot, False, lambda a=a, g=q_guess: closure.solve(robot, a, g))
                if isinstance(ref, ClosureError) and "budget" in str(ref):
                    # 60 iterations of a diverging iteration amplify rounding: the
                    # failure must agree, not the point it wandered to.
                    assert isinstance(ours, ClosureError) and "budget" in str(ours)
                    continue
                if isinstance(ours, Exception) or isinstance(ref, Exception):
                    same_outcome(ours, ref)
                    continue
                same_outcome(ours.q, ref.q, atol=1e-12)
                assert ours.iterations == ref.iterations
                assert ours.violations == ref.violations
                assert ours.smallest_singular_value == pytest.approx(
                    ref.smallest_singular_value, rel=1e-9
                )


def line(target, rows):
    return np.linspace(0.0, 1.0, rows)[:, None] * np.asarray(target)[None, :]


@pytest.mark.parametrize("rows", [2, 7, 41, 301])
@pytest.mark.parametrize("interference", [True, False])
def test_compiled_track_equals_the_python_track(paper_robot, rows, interference):
    # Towards a contact of GH and KL (with interference checks) and beyond it a
    # singularity (without): both stops, at every resolution.
    path = line([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], rows)
    call = lambda: paper_robot.track(path, check_interference=interference)  # noqa: E731
    ours, ref = on(paper_robot, True, call), on(paper_robot, False, call)
    assert isinstance(ref, TrackingError)
    same_outcome(ours, ref)


def test_compiled_track_equals_the_python_track_on_a_loop_and_at_limits():
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL", joint_limits=(-0.2, 0.2))
    demo = closure.demo_path(robot, 120)
    for path in (demo * 0.5, demo * 1.5):  # within the limits, then against them
        call = lambda p=path: robot.track(p)  # noqa: E731
        same_outcome(on(robot, True, call), on(robot, False, call))
    assert isinstance(on(robot, True, lambda: robot.track(demo * 1.5)), TrackingError)


def test_compiled_track_reports_progress_of_every_row(paper_robot):
    seen = []
    path = line([0.05, 0.0, 0.05, 0.0, -0.05, 0.0], 60)
    saved = kernel.use
    kernel.use = True
    try:
        closure.track(paper_robot, path, progress=lambda t, total: seen.append((t, total)))
    finally:
        kernel.use = saved
    assert seen == [(t, 59) for t in range(1, 60)]


@pytest.mark.parametrize("limits", [None, (-0.15, 0.15)])
def test_solve_closure_short_path_agrees_with_solve(limits, rng):
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL", joint_limits=limits)
    inputs = [rng.uniform(-s, s, 6) for s in (0.05, 0.2, 0.8, 3.0) for _ in range(10)]
    inputs += [np.array([0.1, np.nan, 0, 0, 0, 0]), np.array([np.inf, 0, 0, 0, 0, 0])]
    inputs += [[0.1] * 6, np.zeros(6, dtype=np.float32) + 0.1, np.full(5, 0.1)]
    for a in inputs:
        try:
            expected = on(robot, False, lambda a=a: closure.solve(robot, a).q)
            if isinstance(expected, Exception):
                raise expected
        except lkm_pin.LKMError as error:
            with pytest.raises(type(error)) as raised:
                robot.solve_closure(a)
            assert str(raised.value).split(" (after")[0] == str(error).split(" (after")[0]
            continue
        np.testing.assert_allclose(robot.solve_closure(a), expected, rtol=0, atol=1e-12)


def test_an_error_in_the_clearance_callback_reaches_the_caller(monkeypatch):
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    interference = robot.interference
    measure = interference.clearance_here
    calls = []

    def failing(model, data):
        calls.append(1)
        if len(calls) > 2:
            raise KeyError("no distance today")
        return measure(model, data)

    monkeypatch.setattr(interference, "clearance_here", failing)
    path = line([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], 301)  # needs many measurements
    with pytest.raises(KeyError, match="no distance today"):
        robot.track(path)
    assert len(calls) == 3


def test_a_model_the_kernel_cannot_build_runs_on_python(monkeypatch):
    monkeypatch.setattr(kernel, "_JOINT_TYPES", {})
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    q = robot.solve_closure(np.full(6, 0.05))
    problem = closure.closure_problem(robot)
    assert problem.compiled() is None
    assert "no joint type JointModelRUBZ" in problem.kernel_unavailable
    monkeypatch.setattr(kernel, "use", False)
    np.testing.assert_array_equal(q, robot.solve_closure(np.full(6, 0.05)))


def test_settings_are_passed_in_the_order_the_kernel_reads_them():
    source = (Path(closure.__file__).parent / "_kernel.cpp").read_text()
    struct = re.search(r"struct Settings \{(.*?)\};", source, re.S).group(1)
    fields = [name.strip() for line in struct.split(";") for name in line.split()[1:] if name]
    fields = [f.strip(",") for f in " ".join(fields).split()]
    settings = closure.kernel_settings(1e-10)
    assert list(settings) == fields
    expected = {
        "tolerance": closure.SOLVE_TOLERANCE,
        "corrector_iterations": closure.CORRECTOR_ITERATIONS,
        "chord_iterations": closure.CHORD_ITERATIONS,
        "max_joint_step": closure.MAX_JOINT_STEP,
        "max_halvings": closure.MAX_HALVINGS,
        "track_singular_tolerance": closure.TRACK_SINGULAR_TOLERANCE,
        "correction_ratio": closure.TRACK_CORRECTION_RATIO,
        "absolute_step": closure.TRACK_ABSOLUTE_STEP,
    }
    assert {name: settings[name] for name in expected} == expected


@pytest.mark.parametrize(
    ("constant", "value"),
    [
        ("MAX_JOINT_STEP", 1e-6),  # every step too long: stops with "a joint would turn"
        ("CORRECTOR_ITERATIONS", 1),
        ("CHORD_ITERATIONS", 0),
        ("CHORD_CONTRACTION", 1e-3),
        ("MAX_HALVINGS", 3),
        ("TRACK_CORRECTION_RATIO", 1e-3),
        ("TRACK_SINGULAR_TOLERANCE", 0.03),
        ("REACH_SAFETY", 20.0),
        ("SOLVE_TOLERANCE", 1e-6),
    ],
)
def test_both_implementations_follow_the_same_constants(monkeypatch, constant, value):
    monkeypatch.setattr(closure, constant, value)
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")  # reads them anew
    paths = [line([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], rows) for rows in (3, 40)] + [
        closure.demo_path(robot, 30)
    ]
    outcomes = []
    for path in paths:
        for interference in (True, False):
            call = lambda p=path, i=interference: robot.track(p, check_interference=i)  # noqa: E731
            ours, ref = on(robot, True, call), on(robot, False, call)
            same_outcome(ours, ref)
            outcomes.append(ref)
    ours = on(robot, True, lambda: closure.solve(robot, np.full(6, 0.15)))
    ref = on(robot, False, lambda: closure.solve(robot, np.full(6, 0.15)))
    same_outcome(getattr(ours, "q", ours), getattr(ref, "q", ref))
    if constant == "MAX_JOINT_STEP":
        assert any("a joint would turn" in str(o) for o in outcomes)


def random_robot(rng):
    name = rng.choice(["trefoil", "figure_eight", "trefoil_mirror", "unknot", "torus_2_5"])
    knot = catalog.get(str(name))
    options = {}
    if rng.random() < 0.4:
        options["joint_limits"] = (-0.4, 0.4)
    if rng.random() < 0.5:
        options["cut"] = int(rng.integers(knot.n))
        options["fixed_link"] = int(rng.integers(knot.n))
    robot = lkm_pin.KnotManipulator(knot, **options)
    sets = lkm_pin.admissible_active_sets(robot, limit=200)
    if sets and rng.random() < 0.5:
        robot.set_active(str(rng.choice(sets)))
    return robot


def test_compiled_and_python_agree_on_random_robots_and_paths():
    rng = np.random.default_rng(20261214)
    compared = 0
    for _ in range(12):
        robot = random_robot(rng)
        na = robot.n - 6
        starts = [None]
        modes = on(robot, False, lambda r=robot: r.assembly_modes(np.zeros(r.n - 6), starts=16))
        if not isinstance(modes, Exception) and len(modes) > 1:
            starts.append(modes[1])  # another assembly mode at home
        for q_start in starts:
            amplitude = rng.uniform(-1.0, 1.0, na) * rng.choice([0.2, 0.8, 2.0])
            rows = int(rng.choice([3, 20, 60]))
            s = np.linspace(0.0, 1.0, rows)[:, None]
            path = s * amplitude + 0.05 * np.sin(7.0 * s) * rng.uniform(-1.0, 1.0, na)
            path -= path[0]
            for interference in (True, False):
                call = lambda r=robot, p=path, q=q_start, i=interference: r.track(  # noqa: E731
                    p, q, check_interference=i
                )
                ours, ref = on(robot, True, call), on(robot, False, call)
                same_outcome(ours, ref, atol=1e-9)
                compared += 1
            a = rng.uniform(-0.3, 0.3, na)
            call = lambda r=robot, a=a, q=q_start: closure.solve(r, a, q)  # noqa: E731
            ours, ref = on(robot, True, call), on(robot, False, call)
            same_outcome(getattr(ours, "q", ours), getattr(ref, "q", ref), atol=1e-9)
    assert compared >= 24

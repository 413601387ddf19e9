"""The engine's speed against the unit, measured in the same run.

Run: python benchmarks/bench_engine.py [--rounds R]   (scipy needed for its baseline)

The unit is the Pinocchio calls of one Newton iteration made from Python
(computeJointJacobians, framesForwardKinematics, the weld frames' relative
placement, log6, Jlog6 and the two frames' getFrameJacobian), on the paper's
trefoil at home. Every figure is a median; each round measures the unit and
all figures again, interleaved, and the table gives the median and the range
of the ratios over the rounds.

* ``solve_closure`` from home for seeded random actives within +-0.2 rad
  (those Newton closes from home), per solve: the default branch solve and
  ``branch="any"`` (Newton alone); ``scipy.optimize.least_squares`` on the
  same residual from the same start (2-point Jacobian, tolerances 1e-14);
* the branch solve within +-0.5 rad, the inputs answered by Newton and those
  answered by continuation apart, and the share of inputs Newton answers
  (``solve_branch(...).method``) within +-0.2 and +-0.5 rad;
* ``joint_rates``, ``passive_rates``, ``end_effector_twist`` and
  ``loop_jacobian`` at a closed configuration;
* the batched forms at k = 1000: (k, 6) actives to (k, 12) configurations,
  (k, 12) configurations and (k, 6) rates to rates and twists, per item,
  and the ratio of a single call to a batch item;
* 1000 tracked rows of the demonstration loop, with and without interference;
* the resident memory growth over 5000 ``track`` calls with interference;
* the engine's own C++ primitives of one iteration (``Engine.primitive_times``).
"""

from __future__ import annotations

import os

# numpy's OpenBLAS keeps worker threads busy-waiting after each call; on a
# 2-vCPU machine they take cycles from the thread being timed (measured here:
# Pinocchio's forwardKinematics 0.58 us with one BLAS thread, 1.0 us without).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import resource
import statistics
import time

import numpy as np
import pinocchio as pin
from timing import median_time

import lkm_pin
from lkm_pin import engine as eng


def unit_calls(robot: lkm_pin.KnotManipulator):  # type: ignore[no-untyped-def]
    """The Pinocchio calls of one Newton iteration, made from Python."""
    model = robot.model
    data = model.createData()
    ghost = model.getFrameId(f"link_{robot.loop.layout.closed_link}_ghost")
    real = model.getFrameId(f"link_{robot.loop.layout.closed_link}")
    q = robot.to_pinocchio(np.zeros(robot.n))

    def unit() -> None:
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[ghost].actInv(data.oMf[real])
        pin.log6(M)
        pin.Jlog6(M)
        pin.getFrameJacobian(model, data, ghost, pin.LOCAL)
        pin.getFrameJacobian(model, data, real, pin.LOCAL)

    return unit


def scipy_solver(robot: lkm_pin.KnotManipulator):  # type: ignore[no-untyped-def]
    """Scipy least_squares on the weld's error as a function of the passive angles."""
    from scipy.optimize import least_squares

    model, data = robot.model, robot.model.createData()
    weld, weld_data = robot.weld, robot.weld.createData()

    def solve(a: np.ndarray) -> object:
        q = np.zeros(robot.n)
        q[robot.active_columns] = a

        def residual(x: np.ndarray) -> np.ndarray:
            q[robot.passive_columns] = x
            pin.forwardKinematics(model, data, robot.to_pinocchio(q))
            weld.calc(model, data, weld_data)
            return np.array(weld_data.constraint_position_error)

        return least_squares(residual, np.zeros(6), xtol=1e-14, ftol=1e-14, gtol=1e-14)

    return solve


def rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() // 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()

    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    unit = unit_calls(robot)
    rng = np.random.default_rng(0)
    inputs = []
    for a in rng.uniform(-0.2, 0.2, (args.samples, 6)):
        try:
            robot.solve_closure(a, branch="any")
            inputs.append(a)
        except lkm_pin.ClosureError:
            pass
    compared = inputs[:60]
    iterations = np.mean(
        [lkm_pin.analysis.closure.solve(robot.loop, robot.actuation, a).iterations for a in inputs]
    )
    q = robot.solve_closure(inputs[0])
    rates = rng.normal(size=6)
    k = 1000
    A = np.array([inputs[i % len(inputs)] for i in range(k)])
    Q = robot.solve_closure(A)
    R = rng.normal(size=(k, 6))
    path = robot.demo_path(1000)
    try:
        scipy_solve = scipy_solver(robot)
    except ImportError:
        scipy_solve = None
    shares = {}
    by_method: dict[str, list[np.ndarray]] = {"newton": [], "continuation": []}
    for spread in (0.2, 0.5):
        answered = 0
        for a in np.random.default_rng(1).uniform(-spread, spread, (1000, 6)):
            try:
                result = lkm_pin.analysis.closure.solve_branch(robot.loop, robot.actuation, a)
            except lkm_pin.ClosureError:
                continue
            answered += result.method == "newton"
            if spread == 0.5:
                by_method[result.method].append(a)
        shares[spread] = answered / 1000

    rows: dict[str, list[float]] = {}
    times: dict[str, list[float]] = {}

    def record(name: str, seconds: float, base: float) -> None:
        times.setdefault(name, []).append(seconds)
        rows.setdefault(name, []).append(seconds / base)

    for _ in range(args.rounds):
        u = statistics.median(median_time(unit, 500) for _ in range(3))
        record("unit: Pinocchio calls of one Newton iteration from Python", u, u)
        solve = statistics.median(
            median_time(lambda a=a: robot.solve_closure(a), 15) for a in compared
        )
        record(f"solve_closure from home, +-0.2 rad ({iterations:.1f} iterations)", solve, u)
        any_branch = statistics.median(
            median_time(lambda a=a: robot.solve_closure(a, branch="any"), 15) for a in compared
        )
        record("solve_closure branch='any' (Newton alone), same inputs", any_branch, u)
        for method, chosen in by_method.items():
            t = statistics.median(
                median_time(lambda a=a: robot.solve_closure(a), 3) for a in chosen[:30]
            )
            record(f"solve_closure +-0.5 rad, answered by {method}", t, u)
        if scipy_solve is not None:
            t = statistics.median(median_time(lambda a=a: scipy_solve(a), 1) for a in compared[:20])
            record("scipy least_squares, same residual and start", t, u)
        single = {
            "joint_rates": median_time(lambda: robot.joint_rates(rates, q), 2000),
            "passive_rates": median_time(lambda: robot.passive_rates(rates, q), 2000),
            "end_effector_twist": median_time(lambda: robot.end_effector_twist(rates, q), 2000),
            "loop_jacobian": median_time(lambda: robot.loop_jacobian(q), 2000),
        }
        for name, t in single.items():
            record(name, t, u)
        batch_solve = median_time(lambda: robot.solve_closure(A), 3) / k
        batch_rates = median_time(lambda: robot.joint_rates(R, Q), 5) / k
        batch_twist = median_time(lambda: robot.end_effector_twists(R, Q), 5) / k
        record("solve_closure batch k = 1000, per item", batch_solve, u)
        record("joint_rates batch k = 1000, per item", batch_rates, u)
        record("end_effector_twist batch k = 1000, per item", batch_twist, u)
        rows.setdefault("single solve / batch item", []).append(solve / batch_solve)
        rows.setdefault("single joint_rates / batch item", []).append(
            single["joint_rates"] / batch_rates
        )
        rows.setdefault("single end_effector_twist / batch item", []).append(
            single["end_effector_twist"] / batch_twist
        )
        record(
            "track 1000 rows, interference checked", median_time(lambda: robot.track(path), 5), u
        )
        record(
            "track 1000 rows, no interference",
            median_time(lambda: robot.track(path, check_interference=False), 5),
            u,
        )

    print(
        f"trefoil a, b, c = 150, 100, 50, active ABCJKL; {len(inputs)} of {args.samples} random "
        f"actives within +-0.2 rad close from home; {args.rounds} rounds"
    )
    print(
        f"the branch solve's Newton answers {shares[0.2]:.1%} of 1000 inputs within +-0.2 rad "
        f"and {shares[0.5]:.1%} within +-0.5 rad without continuation"
    )
    print(f"{'':<62}{'median':>12}{'ratio to the unit (range)':>32}")
    for name, ratios in rows.items():
        if name in times:
            t = statistics.median(times[name])
            shown = f"{t * 1e3:9.2f} ms" if t > 1e-3 else f"{t * 1e6:9.2f} us"
            print(
                f"{name:<62}{shown:>12}{statistics.median(ratios):10.2f}x"
                f"  ({min(ratios):.2f}-{max(ratios):.2f})"
            )
        else:
            print(
                f"{name:<62}{'':>12}{statistics.median(ratios):10.1f}x"
                f"  ({min(ratios):.1f}-{max(ratios):.1f})"
            )

    short = robot.line_path([0.05, -0.03, 0.04, 0.02, -0.05, 0.03], 8)
    for _ in range(200):
        robot.track(short)
    before = rss_kib()
    start = time.perf_counter()
    for _ in range(5000):
        robot.track(short)
    elapsed = time.perf_counter() - start
    print(
        f"memory: resident set {rss_kib() - before:+d} KiB over 5000 track() calls with "
        f"interference checks ({elapsed * 1e6 / 5000:.0f} us each)"
    )
    engine = eng.engine_for(robot.loop, robot.actuation)
    primitives = engine.primitive_times(np.full(robot.n, 0.1), 100000)
    print(
        "engine primitives (C++, per call): "
        + ", ".join(f"{name} {seconds * 1e9:.0f} ns" for name, seconds in primitives.items())
    )


if __name__ == "__main__":
    main()

"""Closure solve, path tracking and velocity analysis, timed against baselines in one run.

Run: python benchmarks/bench_closure.py [--samples N]   (needs scipy: pip install scipy)

For seeded random active angles within +-0.2 rad of home (those for which a
closed configuration exists), it reports the median time of:

* ``solve_closure`` from home, next to (a) ``scipy.optimize.least_squares`` on
  the same residual (the 6D closure error as a function of the passive angles,
  evaluated with Pinocchio's forward kinematics and the constraint), from the
  same start, with its default 2-point Jacobian and xtol = ftol = gtol = 1e-14,
  and (b) the bare Pinocchio calls of one Newton iteration, made from Python
  (computeJointJacobians, the constraint's calc with log6, getConstraintJacobian, Jlog6);
  solve_closure starts from home moved along its tangent (the first-order
  prediction), so scipy is also timed from that start;
* one ``track`` step (a 1000-row path, time per row) and the whole 1000 rows;
* the velocity analysis (``joint_rates``) at home.

The solve and the tracker are timed on the compiled kernels (the default when
built) and on the Python implementation (``lkm_pin.kernel.use = False``).
Ratios are of medians measured in this run; iteration counts are means.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares
from timing import median_time

import lkm_pin
from lkm_pin import closure, kernel


def python_implementation(fn):  # type: ignore[no-untyped-def]
    """Fn run with the compiled kernels switched off."""

    def run() -> object:
        kernel.use = False
        try:
            return fn()
        finally:
            kernel.use = True

    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=200)
    args = parser.parse_args()
    if not kernel.enabled():
        raise SystemExit(f"the compiled kernels are not in use: {kernel.unavailable_reason()}")

    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    model, data = robot.model, robot.data
    cm, cd = robot.constraint_model, robot.constraint_data
    rng = np.random.default_rng(0)
    candidates = rng.uniform(-0.2, 0.2, (args.samples, 6))
    inputs = []
    for a in candidates:
        try:
            robot.solve_closure(a)
            inputs.append(a)
        except lkm_pin.ClosureError:
            pass
    print(
        f"trefoil a, b, c = 150, 100, 50; {len(inputs)} of {len(candidates)} random active "
        "inputs within +-0.2 rad close from home (the damped Newton from home does not close "
        "the others; a multi-start search may)"
    )

    # (b) bare Pinocchio calls of one iteration, at home
    q_pin = robot.to_pinocchio(np.zeros(12))

    def bare() -> None:
        pin.computeJointJacobians(model, data, q_pin)
        cm.calc(model, data, cd)  # includes log6 of c1Mc2
        J = pin.getConstraintJacobian(model, data, cm, cd)
        pin.Jlog6(cd.c1Mc2.inverse()) @ J

    t_bare = statistics.median(median_time(bare, 200) for _ in range(5))

    # solve_closure
    iterations = [closure.solve(robot, a).iterations for a in inputs]
    compared = inputs[:50]  # the same inputs for the solver and the scipy baseline
    t_solve = statistics.median(
        median_time(lambda a=a: robot.solve_closure(a), 5) for a in compared
    )
    t_solve_py = statistics.median(
        median_time(python_implementation(lambda a=a: robot.solve_closure(a)), 5) for a in compared
    )

    # (a) scipy least_squares on the same residual, same start
    tangent = closure.closure_problem(robot).home_tangent()

    def scipy_solve(a: np.ndarray, predicted: bool = False) -> object:
        q = np.zeros(12)
        q[robot.active_columns] = a

        def residual(x: np.ndarray) -> np.ndarray:
            q[robot.passive_columns] = x
            pin.forwardKinematics(model, data, robot.to_pinocchio(q))
            cm.calc(model, data, cd)
            return np.array(cd.constraint_position_error)

        start = tangent @ a if predicted else np.zeros(6)
        return least_squares(residual, start, xtol=1e-14, ftol=1e-14, gtol=1e-14)

    scipy_runs = [scipy_solve(a) for a in inputs]
    scipy_nfev = float(np.mean([r.nfev for r in scipy_runs]))
    scipy_err = max(float(np.linalg.norm(r.fun)) for r in scipy_runs)
    t_scipy = statistics.median(median_time(lambda a=a: scipy_solve(a), 1) for a in compared)
    # The same from the first-order prediction solve_closure itself starts from.
    predicted_nfev = float(np.mean([scipy_solve(a, True).nfev for a in inputs]))
    t_scipy_predicted = statistics.median(
        median_time(lambda a=a: scipy_solve(a, True), 1) for a in compared
    )

    # tracking: 1000 rows from home towards a reachable input
    target = inputs[int(np.argmax([np.abs(a).max() for a in inputs]))] * 0.5
    path = np.linspace(0.0, 1.0, 1001)[:, None] * target
    t_track = median_time(lambda: robot.track(path), 5)
    t_free = median_time(lambda: robot.track(path, check_interference=False), 5)
    t_track_py = median_time(python_implementation(lambda: robot.track(path)), 3)

    # one Newton iteration inside the compiled kernel: a solve with a budget of 3
    # iterations less one with 2, from the same start (one that needs more than 3)
    compiled = closure.closure_problem(robot).compiled()
    start_q = robot.to_pinocchio(np.concatenate([[0.2, -0.2, 0.2], np.zeros(6), [0.2, -0.2, 0.2]]))
    start_angles = robot.from_pinocchio(start_q)

    def kernel_solve(budget: int) -> float:
        return median_time(lambda: compiled.solve(start_q, start_angles, budget), 2000)

    t_iteration = statistics.median(kernel_solve(3) - kernel_solve(2) for _ in range(5))

    # velocity analysis
    t_rates = median_time(lambda: robot.joint_rates(np.arange(1.0, 7.0)), 2000)

    print(f"{'':34}{'median':>12}{'ratio':>12}")
    print(f"{'bare Pinocchio calls, 1 iteration':34}{t_bare * 1e6:10.1f}us{1.0:11.1f}x")
    print(
        f"{'solve_closure':34}{t_solve * 1e6:10.1f}us{t_solve / t_bare:11.1f}x   "
        f"{np.mean(iterations):.2f} iterations"
    )
    print(f"{'  the same in Python':34}{t_solve_py * 1e6:10.1f}us{t_solve_py / t_bare:11.1f}x")
    print(
        f"{'scipy least_squares (2-point)':34}{t_scipy * 1e6:10.1f}us{t_scipy / t_bare:11.1f}x   "
        f"{scipy_nfev:.1f} evaluations, final error <= {scipy_err:.1e}"
    )
    print(
        f"{'  the same from the prediction':34}{t_scipy_predicted * 1e6:10.1f}us"
        f"{t_scipy_predicted / t_bare:11.1f}x   {predicted_nfev:.1f} evaluations"
    )
    print(
        f"{'track, per row (1000 rows)':34}{t_track / 1000 * 1e6:10.1f}us"
        f"{t_track / 1000 / t_bare:11.1f}x   whole path {t_track * 1e3:.1f} ms"
    )
    print(
        f"{'  the same without interference':34}{t_free / 1000 * 1e6:10.1f}us"
        f"{t_free / 1000 / t_bare:11.1f}x   whole path {t_free * 1e3:.1f} ms"
    )
    print(
        f"{'  the same in Python':34}{t_track_py / 1000 * 1e6:10.1f}us"
        f"{t_track_py / 1000 / t_bare:11.1f}x   whole path {t_track_py * 1e3:.1f} ms"
    )
    print(
        f"{'one Newton iteration, compiled':34}{t_iteration * 1e6:10.1f}us"
        f"{t_iteration / t_bare:11.1f}x   (a solve with 3 iterations less one with 2)"
    )
    print(f"{'joint_rates at home':34}{t_rates * 1e6:10.1f}us{t_rates / t_bare:11.1f}x")
    print(
        f"solve_closure is {t_scipy / t_solve:.0f}x faster than scipy least_squares from home "
        f"({t_scipy_predicted / t_solve:.0f}x from the prediction), and "
        f"{t_solve / t_bare:.1f}x the bare calls of one iteration "
        f"({t_solve / t_bare / np.mean(iterations):.1f}x per iteration)"
    )


if __name__ == "__main__":
    main()

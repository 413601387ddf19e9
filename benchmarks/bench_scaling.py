"""How the analyses scale with the number of sticks, 12 to 96.

Run: python benchmarks/bench_scaling.py

The knots are the paper's trefoil grown by corner moves (lkm_pin.knots.catalog.grow,
seed 0) to about 12, 24, 48 and 96 sticks; every one is a trefoil with a
full-rank loop Jacobian at home. For each it times (median of repeats, in this
run) the loop Jacobian, the velocity analysis (joint_rates) and a closure solve
from home for active angles of 0.002 rad, and fits t ~ n^k by least squares on
log t against log n.
"""

from __future__ import annotations

import numpy as np
from timing import median_time

import lkm_pin
from lkm_pin.knots import catalog


def main() -> None:
    rows = []
    for target in (12, 24, 48, 96):
        knot = lkm_pin.trefoil() if target == 12 else catalog.grow(lkm_pin.trefoil(), target)
        robot = lkm_pin.KnotManipulator(knot)
        rates = np.ones(knot.n - 6)
        actives = np.full(knot.n - 6, 0.002)
        rows.append(
            (
                knot.n,
                median_time(robot.loop_jacobian, 300),
                median_time(lambda r=robot, x=rates: r.joint_rates(x), 300),
                median_time(lambda r=robot, a=actives: r.solve_closure(a), 50),
            )
        )
    n = np.array([r[0] for r in rows], dtype=float)
    print(f"{'sticks':>7}{'loop_jacobian':>16}{'joint_rates':>14}{'solve_closure':>16}")
    for sticks, tj, tr, ts in rows:
        print(f"{sticks:>7}{tj * 1e6:>14.1f}us{tr * 1e6:>12.1f}us{ts * 1e6:>14.1f}us")
    for column, label in ((1, "loop_jacobian"), (2, "joint_rates"), (3, "solve_closure")):
        t = np.array([r[column] for r in rows])
        exponent = np.polyfit(np.log(n), np.log(t), 1)[0]
        print(f"{label}: time ~ n^{exponent:.2f} (96 vs 12 sticks: {t[-1] / t[0]:.2f}x)")


if __name__ == "__main__":
    main()

"""Velocity analysis timings, as ratios to the bare Pinocchio calls measured in the same run.

Run: python benchmarks/bench_velocity.py [--repeat N]

Baseline: one pass of the Pinocchio calls the loop Jacobian needs
(computeJointJacobians, updateFramePlacements, the constraint's calc and
getConstraintJacobian). Each figure is the median over N timed calls.
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin
from timing import median_time

import lkm_pin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=2000)
    args = parser.parse_args()

    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    model, data = robot.model, robot.data
    cm, cd = robot.constraint_model, robot.constraint_data
    q_pin = robot.to_pinocchio(np.zeros(12))
    rates = np.arange(1.0, 7.0)

    def bare() -> None:
        pin.computeJointJacobians(model, data, q_pin)
        pin.updateFramePlacements(model, data)
        cm.calc(model, data, cd)
        pin.getConstraintJacobian(model, data, cm, cd)

    cases = {
        "bare Pinocchio calls (baseline)": bare,
        "loop_jacobian": robot.loop_jacobian,
        "passive_rates": lambda: robot.passive_rates(rates),
        "end_effector_twist": lambda: robot.end_effector_twist(rates),
        "mobility": robot.mobility,
    }
    results = {name: median_time(fn, args.repeat) for name, fn in cases.items()}
    base = results["bare Pinocchio calls (baseline)"]
    print(f"trefoil, {args.repeat} calls each; median time and ratio to the baseline")
    for name, t in results.items():
        print(f"  {name:<34}{t * 1e6:9.1f} us {t / base:8.1f}x")


if __name__ == "__main__":
    main()

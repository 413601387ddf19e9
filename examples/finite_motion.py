"""Finite motion of the paper's trefoil: close the loop, find assembly modes, track a path.

Run: python examples/finite_motion.py
"""

from __future__ import annotations

import numpy as np

import lkm_pin
from lkm_pin.analysis import closure


def main() -> None:
    # 1. The paper's trefoil, actuated at A, B, C, J, K, L.
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")

    # 2. Close the loop for some active angles (radians, ascending loop order); the
    #    analysis function returns the full result (iterations, closure error).
    result = closure.solve(robot.loop, robot.actuation, [0.1, 0.0, -0.1, 0.05, 0.0, 0.1])
    print("closed configuration:", np.round(result.q, 6))
    print(f"  {result.iterations} iterations, closure error {result.error_norm:.1e}")

    # 3. Every assembly mode at home: an elimination that finds all of them.
    modes = robot.assembly_modes(np.zeros(6))
    print(
        f"{len(modes)} modes of {modes.complex_count} complex solutions, complete: {modes.complete}"
    )
    for k, mode in enumerate(modes, start=1):
        print(f"mode {k}: {np.round(mode.q, 4)}  sigma_min/sigma_max of J_p {mode.sigma:.3g}")

    # 4. Track a loop of active motion and watch the smallest singular value of J_p.
    path = robot.demo_path(rows=101)
    Q = robot.track(path)
    sigma = [robot.singularity(q).jp_singular_values for q in Q[::20]]
    print("sigma_min / sigma_max along the path:", [round(float(s[-1] / s[0]), 4) for s in sigma])
    print("back home:", np.allclose(Q[-1], 0.0, atol=1e-9))

    # 5. Drive it towards a collision of links KL and GH: tracking stops before they touch.
    line = robot.line_path([0.3, -0.2, 0.25, 0.1, -0.3, 0.2], rows=100)
    try:
        robot.track(line)
    except lkm_pin.TrackingError as stop:
        print(f"stopped at row {stop.step}: {stop.reason.value}: {stop.detail}")


if __name__ == "__main__":
    main()

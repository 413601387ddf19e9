"""The paper's Cases 1-3 from the Python API, next to the figures the paper prints.

Run: python examples/paper_cases.py
"""

from __future__ import annotations

import numpy as np

import lkm_pin
from lkm_pin.paper import PAPER_CASES, compare_with_paper


def main() -> None:
    # 1. The paper's trefoil: a, b, c = 150, 100, 50 (a + c = 2 b), joints A..L.
    knot = lkm_pin.trefoil(a=150, b=100, c=50)
    robot = lkm_pin.KnotManipulator(knot, active="ABCJKL", fixed_link=0, end_effector_link=6)
    print(robot)

    # 2. The loop Jacobian at home (Eq. 7), from Pinocchio's constraint Jacobian.
    with np.printoptions(suppress=True, linewidth=120):
        print("loop Jacobian, columns A..L, rows (w; v_O):")
        print(np.round(robot.loop_jacobian(), 9) + 0.0)
    print("mobility (Grubler, instantaneous):", tuple(robot.mobility()))

    # 3. Each case: passive rates (Eq. 10) and end-effector twist (Eq. 15).
    for case in PAPER_CASES:
        twist = robot.end_effector_twist(case.active_rates)
        print(f"\nCase {case.number}: active {case.active_rates}")
        print("  passive DEFGHI:", np.round(robot.passive_rates(case.active_rates), 9) + 0.0)
        print("  twist (w; v_O):", np.round(twist.vector, 9) + 0.0)
        print(
            f"  amplitude {twist.amplitude:.6g} rad/s, pitch {round(twist.pitch, 9) + 0.0:.6g}, "
            f"kind {twist.kind}"
        )

    # 4. Side by side with the printed figures.
    print()
    for row in compare_with_paper(robot):
        status = "agrees" if row.agrees else "DISAGREES: " + row.note
        print(f"Case {row.case} {row.quantity:<14} printed {row.printed.text:<40} {status}")


if __name__ == "__main__":
    main()

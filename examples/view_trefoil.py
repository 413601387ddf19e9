"""Show the paper's trefoil in a browser, with the Case 3 screw axis, until Ctrl-C.

Run: python examples/view_trefoil.py [--seconds N]
"""

from __future__ import annotations

import argparse

import lkm_pin
from lkm_pin.view import Viewer, wait_forever


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=None, help="stop after N seconds")
    args = parser.parse_args()

    # 1. The paper's trefoil; active joints (red) A, B, C, J, K, L.
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")

    # 2. A Meshcat server on 127.0.0.1, stopped when the with block ends.
    with Viewer(robot) as viewer:
        print(f"open {viewer.url}")

        # 3. The end-effector twist of Case 3 as its screw axis.
        viewer.show_twist(robot.end_effector_twist([1, 2, 3, 4, 5, 6]))

        # 4. Serve until Ctrl-C (or --seconds).
        wait_forever(viewer, seconds=args.seconds)


if __name__ == "__main__":
    main()

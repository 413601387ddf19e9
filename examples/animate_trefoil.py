"""Animate a tracked loop of active motion in the browser (Meshcat's play controls).

Run: python examples/animate_trefoil.py [--seconds N] [--live]
"""

from __future__ import annotations

import argparse

import lkm_pin
from lkm_pin.view import Viewer, wait_forever


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=None, help="stop after N seconds")
    parser.add_argument("--live", action="store_true", help="stream frames from Python instead")
    args = parser.parse_args()

    # 1. The paper's trefoil and a closed loop of active angles, home and back.
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    path = robot.demo_path(rows=150)

    # 2. Track it: every row a closed configuration on the home branch.
    configurations = robot.track(path)

    # 3. Send it as a Meshcat animation (or stream it live) and keep serving.
    with Viewer(robot) as viewer:
        print(f"open {viewer.url}  (Controls > Animations to replay)")
        viewer.play(configurations, fps=30, live=args.live)
        wait_forever(viewer, seconds=args.seconds)


if __name__ == "__main__":
    main()

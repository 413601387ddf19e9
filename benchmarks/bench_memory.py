"""Memory and time of building a manipulator, and of one clearance, 12 to 400 sticks.

Run: python benchmarks/bench_memory.py [--repeat R] [--sizes 12 24 ...]

The knots are the paper's trefoil with square-wave bumps on its sticks
(:func:`bumped_trefoil`): the bumps go on the sticks from A to D and from I
back to A, as many sticks added before D as after I, so that the six middle
joints of every size are the trefoil's D..I and the default actuation keeps
the trefoil's invertible J_p. (``lkm_pin.knots.catalog.grow`` makes more
irregular knots but takes minutes at 400 sticks: each move it tries
validates the whole polygon.)

Each size is built ``repeat`` times, each in a fresh Python process, so that
nothing is shared between measurements: the child makes the knot, then
measures ``KnotManipulator(knot)`` (URDF, Pinocchio model, capsules, home
checks, the default actuation's engine): the wall time and the increase of
the peak resident set (``VmHWM`` of ``/proc/self/status``, reset through
``/proc/self/clear_refs`` just before the build, measured against the
resident set at that point). It then times ``robot.clearance(q)`` (median
of repeated calls) at home and at seeded random configurations (every angle
within +-0.1 rad; the clearance does not need a closed configuration).
The table gives the medians over the processes.
"""

from __future__ import annotations

import os

# One OpenBLAS thread, as in bench_engine.py: idle workers busy-wait and slow the timed thread.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from timing import median_time

import lkm_pin
from lkm_pin.knots import LatticeKnot
from lkm_pin.manipulator import KnotManipulator  # Pinocchio loaded before any measurement

SIZES = (12, 24, 48, 100, 200, 400)

#: Sticks of the trefoil that take bumps: before D (A->B, B->C, C->D) and after I.
BEFORE_D = (0, 1, 2)
AFTER_I = (8, 9, 10, 11)


def _bump(a: np.ndarray, b: np.ndarray, up: np.ndarray, added: int) -> list[np.ndarray]:
    """Vertices after a that replace stick a -> b by a square wave adding ``added`` sticks.

    k segments along the stick, alternately at height 0 and ``up``, joined by
    k - 1 connectors: 2 k - 2 sticks added for odd k (the wave ends at height
    0), 2 k - 1 for even k (a last connector comes down to b).
    """
    if added == 0:
        return []
    k = added // 2 + 1 if added % 4 == 0 else (added + 1) // 2
    points: list[np.ndarray] = []
    for t in range(1, k):
        p = a + (b - a) * t / k
        points += [p, p + up] if t % 2 == 1 else [p + up, p]
    if k % 2 == 0:
        points.append(b + up)
    return points


def _split(total: int, sticks: int) -> list[int]:
    """Sticks added to each of ``sticks`` sticks, summing to total, as even as the waves allow.

    Each share is 0 or 3 (mod 4) (see :func:`_bump`), the last one a multiple
    of 4: its wave ends at height 0, so that the joint after it keeps its axis.
    """

    def shares(left: int, count: int) -> list[int] | None:
        if count == 1:
            return [left] if left >= 0 and left % 4 == 0 else None
        even = left // count
        for value in sorted(range(max(0, even - 4), even + 5), key=lambda v: abs(v - even)):
            if value % 4 in (0, 3) and (rest := shares(left - value, count - 1)) is not None:
                return [value, *rest]
        return None

    found = shares(total, sticks)
    if found is None:
        raise ValueError(f"cannot split {total} added sticks over {sticks} sticks")
    return found


def bumped_trefoil(sticks: int) -> LatticeKnot:
    """The paper's trefoil with square-wave bumps, ``sticks`` sticks (12 + an even number)."""
    knot = lkm_pin.trefoil()
    if sticks == knot.n:
        return knot
    if sticks < 18 or sticks % 2:
        raise ValueError("12, or an even number of sticks from 18")
    side = (sticks - knot.n) // 2
    added = dict(zip(BEFORE_D, _split(side, len(BEFORE_D)), strict=True))
    added.update(zip(AFTER_I, _split(side, len(AFTER_I)), strict=True))
    height = float(knot.lengths.min()) / 10.0
    v = knot.vertices
    out: list[np.ndarray] = []
    for i in range(knot.n):
        a, b = v[i], v[(i + 1) % knot.n]
        out.append(a)
        axis = int(np.argmax(np.abs(b - a)))
        after = int(np.argmax(np.abs(v[(i + 2) % knot.n] - b)))
        up = next(c for c in range(3) if c not in (axis, after))
        out += _bump(a, b, height * np.eye(3)[up], added.get(i, 0))
    return LatticeKnot(np.array(out), name=f"trefoil_bumped_{sticks}")


def _status_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def child(sticks: int) -> dict[str, float]:
    """One measurement, in this (fresh) process."""
    knot = bumped_trefoil(sticks)
    Path("/proc/self/clear_refs").write_text("5")  # reset VmHWM to the current resident set
    before = _status_kib("VmRSS")
    start = time.perf_counter()
    robot = KnotManipulator(knot)
    build = time.perf_counter() - start
    peak = _status_kib("VmHWM") - before
    home = np.zeros(knot.n)
    rng = np.random.default_rng(0)
    configurations = [rng.uniform(-0.1, 0.1, knot.n) for _ in range(10)]
    calls = max(5, 20000 // knot.n)
    random_times = [
        median_time(lambda q=q: robot.clearance(q), max(3, calls // 10)) for q in configurations
    ]
    return {
        "sticks": knot.n,
        "build_s": build,
        "peak_mib": peak / 1024.0,
        "clearance_home_s": median_time(lambda: robot.clearance(home), calls),
        "clearance_random_s": statistics.median(random_times),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="processes per size")
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child)))
        return
    print(
        f"{'sticks':>7}{'build':>10}{'peak RSS +':>13}{'clearance, home':>18}"
        f"{'clearance, random q':>22}"
    )
    for sticks in args.sizes:
        runs = []
        for _ in range(args.repeat):
            out = subprocess.run(
                [sys.executable, __file__, "--child", str(sticks)],
                check=True,
                capture_output=True,
                text=True,
            )
            runs.append(json.loads(out.stdout))

        def med(key: str, runs: list[dict[str, float]] = runs) -> float:
            return statistics.median(r[key] for r in runs)

        print(
            f"{int(runs[0]['sticks']):>7}{med('build_s'):>9.2f}s{med('peak_mib'):>9.0f} MiB"
            f"{med('clearance_home_s') * 1e6:>16.1f}us{med('clearance_random_s') * 1e6:>20.1f}us",
            flush=True,
        )


if __name__ == "__main__":
    main()

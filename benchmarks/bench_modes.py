"""The complete assembly-mode enumeration against one solve, measured in the same run.

Run: python benchmarks/bench_modes.py [--rounds R] [--inputs K]

For K seeded actives within +-0.2 rad (and, separately, +-0.5 rad) of home
on the paper's trefoil, each round times, interleaved:

* the unit (the Pinocchio calls of one Newton iteration made from Python,
  as in bench_engine.py);
* ``solve_closure`` from home (the fast path of one closed configuration);
* ``assembly_modes``: every real mode, certified, through the Python API
  (elimination, eigenvalues, Newton polish, sigma, clearance of each mode);
* the engine's ``assembly_modes`` alone (no Python result objects).

Every figure is a median over the inputs; the table gives the median over
rounds and the range, with the ratio of ``assembly_modes`` to one
``solve_closure`` (the target is at most 100x).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import statistics
from collections import Counter

import numpy as np
from bench_engine import unit_calls
from timing import median_time

import lkm_pin
from lkm_pin.analysis.modes import assembly_modes
from lkm_pin.engine import engine_for


def per_input(fn, inputs: np.ndarray, repeat: int = 5) -> float:  # type: ignore[no-untyped-def]
    """Median over inputs of each input's median time [s]."""
    return statistics.median(median_time(lambda a=a: fn(a), repeat) for a in inputs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--inputs", type=int, default=100)
    args = parser.parse_args()
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil(), active="ABCJKL")
    engine = engine_for(robot.loop, robot.actuation)
    unit = unit_calls(robot)
    rng = np.random.default_rng(0)
    near = rng.uniform(-0.2, 0.2, (args.inputs, 6))
    near = np.array([a for a in near if engine.close(a) is not None])
    wide = rng.uniform(-0.5, 0.5, (args.inputs, 6))
    rows: dict[str, list[float]] = {}
    ratios: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        u = median_time(unit, 2000)
        solve = per_input(robot.solve_closure, near)
        figures = {
            "unit (one Newton iteration's Pinocchio calls)": u,
            "solve_closure from home, +-0.2 rad": solve,
            "assembly_modes, +-0.2 rad": per_input(
                lambda a: assembly_modes(robot.loop, robot.actuation, a), near
            ),
            "assembly_modes, +-0.5 rad": per_input(
                lambda a: assembly_modes(robot.loop, robot.actuation, a), wide
            ),
            "engine.assembly_modes alone, +-0.2 rad": per_input(engine.assembly_modes, near),
        }
        for name, seconds in figures.items():
            rows.setdefault(name, []).append(seconds)
            ratios.setdefault(name, []).append(seconds / solve)
    print(f"{len(near)} inputs within +-0.2 rad that close from home, {len(wide)} within +-0.5")
    print(f"{'':48s} {'median':>10s} {'x solve_closure (range)':>28s}")
    for name, values in rows.items():
        r = ratios[name]
        print(
            f"{name:48s} {statistics.median(values) * 1e6:8.1f} us "
            f"{statistics.median(r):10.1f}x ({min(r):.1f}-{max(r):.1f})"
        )
    counts = [len(assembly_modes(robot.loop, robot.actuation, a)) for a in wide]
    print("real modes over the +-0.5 rad inputs:", dict(sorted(Counter(counts).items())))


if __name__ == "__main__":
    main()

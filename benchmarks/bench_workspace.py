"""Workspace sampling throughput: with and without interference checks, 1 process and 2.

Run: python benchmarks/bench_workspace.py [--samples N]

Prints samples per second for each setting (the median of --repeat runs),
measured in this run, and ratios to
the serial run without interference checking. The same seed is used throughout,
so every setting does the same samples (the results are checked to agree).
"""

from __future__ import annotations

import argparse
import statistics
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import lkm_pin
from lkm_pin.analysis.workspace import WorkspaceResult


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=400)
    parser.add_argument("--range", type=float, default=0.3)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    # Untimed: first-use costs (imports of the summary's hull, the solver's set-up).
    robot.sample_workspace(4, args.range, seed=1, progress=False)
    rates: dict[str, float] = {}

    def run(check: bool, workers: int) -> WorkspaceResult:
        if workers == 1:
            return robot.sample_workspace(
                args.samples, args.range, seed=0, check_interference=check, progress=False
            )
        with ProcessPoolExecutor(workers) as pool:
            return robot.sample_workspace(
                args.samples,
                args.range,
                seed=0,
                executor=pool,
                check_interference=check,
                progress=False,
            )

    results = {}
    for check in (False, True):
        for workers in (1, 2):
            label = f"{'with' if check else 'without'} interference, {workers} process" + (
                "es" if workers > 1 else ""
            )
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                result = run(check, workers)
                times.append(time.perf_counter() - start)
            rates[label] = args.samples / statistics.median(times)
            results[(check, workers)] = result
    for check in (False, True):
        assert results[(check, 1)].reasons == results[(check, 2)].reasons
        assert np.array_equal(
            results[(check, 1)].configurations, results[(check, 2)].configurations
        )
    base = rates["without interference, 1 process"]
    print(
        f"trefoil, {args.samples} samples within +-{args.range:g} rad "
        f"(kept: {results[(True, 1)].summary.kept} with interference checks, "
        f"{results[(False, 1)].summary.kept} without)"
    )
    for label, rate in rates.items():
        print(f"  {label:<38}{rate:9.1f} samples/s {rate / base:7.2f}x")


if __name__ == "__main__":
    main()

"""Workspace sampling throughput: with and without interference checks, 1 process and 2.

Run: python benchmarks/bench_workspace.py [--samples N]

Prints samples per second for each setting, measured in this run, and ratios to
the serial run without interference checking. The same seed is used throughout,
so every setting does the same samples (the results are checked to agree).
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

import lkm_pin
from lkm_pin import workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--samples", type=int, default=400)
    parser.add_argument("--range", type=float, default=0.3)
    args = parser.parse_args()
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    rates: dict[str, float] = {}
    results = {}
    for check in (False, True):
        for workers in (1, 2):
            label = f"{'with' if check else 'without'} interference, {workers} process" + (
                "es" if workers > 1 else ""
            )
            start = time.perf_counter()
            if workers == 1:
                result = workspace.sample(
                    robot,
                    args.samples,
                    args.range,
                    seed=0,
                    check_interference=check,
                    progress=False,
                )
            else:
                with ProcessPoolExecutor(workers) as pool:
                    result = workspace.sample(
                        robot,
                        args.samples,
                        args.range,
                        seed=0,
                        executor=pool,
                        check_interference=check,
                        progress=False,
                    )
            elapsed = time.perf_counter() - start
            rates[label] = args.samples / elapsed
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

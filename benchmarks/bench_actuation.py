"""Throughput of the actuation sweep, per worker, and its scaling from 1 to 2 workers.

Run: python benchmarks/bench_actuation.py [--sets K] [--samples N] [--rounds R]

On the paper's trefoil, the first K admissible active sets in label order
(each evaluated with N workspace samples within +-0.3 rad, interference
checked) are swept by ``lkm_pin.actuation.rank`` with an output file (rows
appended as they finish, the file ranked at the end, as ``lkm actuation -o``),
in each round:

* in this process (no executor);
* on a Dask LocalCluster of 1 worker and of 2 workers (``dask_executor``, as
  ``lkm actuation --workers``);
* on a process pool of 2 (``lkm_pin.workers.process_pool``).

Each executor is started before its clock and closed after it, so no idle
cluster shares the cores with the one being timed; each is warmed by one set
first (a worker builds its loop model once). It prints the median over
rounds of sets per second, sets per second per worker, the speed-up of 2
workers over 1 and the efficiency (speed-up / 2), and the unit (the
Pinocchio calls of one Newton iteration made from Python, measured in this
run) with the time of one set and of one tracked sample in units. Every
run's rows are checked to equal the first run's.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from bench_engine import unit_calls
from timing import median_time

import lkm_pin
from lkm_pin.workers import dask_executor, process_pool, stop_pool


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sets", type=int, default=12)
    parser.add_argument("--samples", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    sets = robot.admissible_active_sets()[: args.sets]
    lkm_pin.actuation.rank(robot, samples=4, sets=sets[:1], progress=False)  # first-use costs
    scratch = Path(tempfile.mkdtemp(prefix="bench_actuation."))

    def sweep(executor: Executor | None) -> tuple[float, object]:
        output = scratch / "ranking.csv"
        output.unlink(missing_ok=True)
        start = time.perf_counter()
        ranking = lkm_pin.actuation.rank(
            robot,
            samples=args.samples,
            sets=sets,
            executor=executor,
            output=output,
            progress=False,
        )
        return time.perf_counter() - start, ranking.rows

    @contextlib.contextmanager
    def pool_of_two() -> Iterator[Executor]:
        pool = process_pool(2)
        try:
            yield pool
        finally:
            stop_pool(pool)

    where: dict[
        str, tuple[int, Callable[[], contextlib.AbstractContextManager[Executor | None]]]
    ] = {
        "this process": (1, lambda: contextlib.nullcontext(None)),
        "Dask, 1 worker": (1, lambda: dask_executor(workers=1)),
        "Dask, 2 workers": (2, lambda: dask_executor(workers=2)),
        "process pool of 2": (2, pool_of_two),
    }
    times: dict[str, list[float]] = {name: [] for name in where}
    reference = None
    units = []
    try:
        for _ in range(args.rounds):
            units.append(median_time(unit_calls(robot), 2000))
            for name, (_, start) in where.items():
                with start() as executor:
                    if executor is not None:
                        lkm_pin.actuation.rank(
                            robot, samples=4, sets=sets[:1], executor=executor, progress=False
                        )
                    took, rows = sweep(executor)
                times[name].append(took)
                if reference is None:
                    reference = rows
                assert rows == reference, f"{name}: rows differ from the first run's"
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    unit = statistics.median(units)
    print(
        f"trefoil, {len(sets)} active sets x {args.samples} workspace samples (+-0.3 rad, "
        f"interference checked), median of {args.rounds} rounds; "
        f"cores available: {len(os.sched_getaffinity(0))}"
    )
    print(f"{'where':<20}{'sweep [s]':>10}{'sets/s':>9}{'sets/s/worker':>15}{'vs 1 worker':>13}")
    base = statistics.median(times["Dask, 1 worker"])
    for name, values in times.items():
        took = statistics.median(values)
        rate = len(sets) / took
        print(
            f"{name:<20}{took:>10.2f}{rate:>9.3f}{rate / where[name][0]:>15.3f}"
            f"{base / took:>12.2f}x"
        )
    speedup = base / statistics.median(times["Dask, 2 workers"])
    print(f"Dask 2 workers over 1: speed-up {speedup:.2f}x, efficiency {speedup / 2:.0%}")
    per_set = statistics.median(times["this process"]) / len(sets)
    print(
        f"unit (one Newton iteration's Pinocchio calls from Python): {unit * 1e6:.1f} us; "
        f"one set {per_set:.2f} s = {per_set / unit:.3g} units; one tracked sample "
        f"{per_set / args.samples * 1e3:.2f} ms = {per_set / args.samples / unit:.0f} units"
    )


if __name__ == "__main__":
    main()

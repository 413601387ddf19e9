"""A Dask ``LocalCluster`` host: ``python -m lkm_pin._cluster WORKERS``.

Started by :func:`lkm_pin.workers.dask_executor` in a session of its own. It
ignores SIGINT before anything else, so its workers (spawned by their
nannies, restarted ones too) inherit that and a terminal's Ctrl-C, which
is the owner's to handle, never reaches or interrupts them. It prints
``address=tcp://...`` once the cluster is up, then keeps it until its
standard input closes (the owner closed it, or died), and closes it.
"""

from __future__ import annotations

import signal
import sys


def main(argv: list[str]) -> int:
    """Run a LocalCluster of argv[0] workers until standard input closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import logging

    from distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=int(argv[0]),
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    try:
        print(f"address={cluster.scheduler_address}", flush=True)
        sys.stdin.read()  # until EOF
    finally:
        cluster.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

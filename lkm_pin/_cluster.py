"""A Dask ``LocalCluster`` host: ``python -m lkm_pin._cluster WORKERS FD``.

Started by :func:`lkm_pin.workers.dask_executor` in a session of its own. It
ignores SIGINT before anything else, so its workers (spawned by their
nannies, restarted ones too) inherit that: a terminal's Ctrl-C is the
owner's to handle and never interrupts them. It writes
``address=tcp://...`` to the file descriptor FD (a pipe from the owner,
kept from the workers) once the cluster is up, then keeps the cluster until
its standard input closes (the owner closed it, or died), and closes it.
"""

from __future__ import annotations

import os
import signal
import sys


def main(argv: list[str]) -> int:
    """Run a LocalCluster of argv[0] workers until standard input closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    count, channel = int(argv[0]), int(argv[1])
    os.set_inheritable(channel, False)  # the workers must not hold the owner's pipe
    import logging

    from distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=count,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    )
    try:
        os.write(channel, f"address={cluster.scheduler_address}\n".encode())
        os.close(channel)
        sys.stdin.buffer.read()  # until EOF
    finally:
        cluster.close()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

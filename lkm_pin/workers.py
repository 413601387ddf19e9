"""Process pools whose workers never outlive, or out-wait, the process that owns them.

:func:`process_pool` starts a ``ProcessPoolExecutor`` whose workers

* ignore SIGINT from birth: Ctrl-C in a terminal reaches the whole process
  group, and it is the owner's to handle (:func:`stop_pool`), not theirs;
* watch their parent: a thread in each worker ends it (``os._exit``) within
  :data:`PARENT_POLL` seconds of the parent's death, whatever signal killed
  it (SIGTERM, SIGKILL, a crash), since the parent cannot clean up after a
  SIGKILL.

:func:`stop_pool` is the owner's side: cancel the queued work and end the
running workers at once, instead of waiting for their chunks to finish.

:func:`check_workers` refuses more workers than the cores this process may
use: on a machine with c cores, c + 1 processes of this CPU-bound work only
compete for the cores and each costs its own interpreter and loop model.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from concurrent.futures import Executor, ProcessPoolExecutor

from .errors import InputError
from .inputs import check_count

#: How often a worker checks that its parent is alive [s].
PARENT_POLL = 0.2
#: How long stop_pool waits for a terminated worker before killing it [s].
TERMINATE_GRACE = 1.0


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def check_workers(workers: object, option: str = "workers") -> int:
    """A worker count between 1 and :func:`available_cores`, else an InputError."""
    count = check_count(option, workers, 1, "a positive whole number of worker processes")
    cores = available_cores()
    if count > cores:
        raise InputError(
            option,
            workers,
            f"at most {cores}, the cores this process may use (more processes would "
            "only compete for them)",
        )
    return count


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL)
    os._exit(1)


#: The signals held back while workers are forked.
_HELD = {signal.SIGINT, signal.SIGTERM}


def _start_worker(parent: int) -> None:
    """Initializer of each worker: its own signal dispositions, then watch the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)  # a SIGTERM already sent ends it now
    threading.Thread(target=_watch, args=(parent,), daemon=True, name="lkm-parent-watch").start()


def _ready() -> int:
    return os.getpid()


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` processes started now, as the module docstring says.

    SIGINT and SIGTERM are blocked while the workers are forked (a fork
    inherits the mask): a worker sets its own dispositions (SIGINT ignored,
    SIGTERM fatal) before it takes either, and this process takes a Ctrl-C
    that came meanwhile once the pool has started, as its own handler says.
    """
    count = check_workers(workers)
    signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        pool = ProcessPoolExecutor(count, initializer=_start_worker, initargs=(os.getpid(),))
    except BaseException:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)
        raise
    try:
        pool.submit(_ready).result()  # starts every worker (fork starts them all at once)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)
        _ready()  # a Python call: a signal that was held is handled here, inside the try
    except BaseException:  # a failure, or a Ctrl-C held while the workers started
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _HELD)
        stop_pool(pool)
        raise
    return pool


def stop_pool(pool: Executor) -> None:
    """Cancel the queued work of a pool and end its running workers now.

    For a ``ProcessPoolExecutor`` the workers are terminated (SIGTERM, then
    SIGKILL after :data:`TERMINATE_GRACE` s); any other executor is shut down
    without waiting, its running tasks left to finish.
    """
    # Python 3.14 has terminate_workers(); before it, the pool's processes are
    # reachable only through its private table, read before shutdown clears it.
    handles = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in handles:
        with contextlib.suppress(Exception):
            process.terminate()
    deadline = time.monotonic() + TERMINATE_GRACE
    for process in handles:
        with contextlib.suppress(Exception):
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(TERMINATE_GRACE)

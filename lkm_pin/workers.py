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

:func:`dask_executor` is the way past one machine: an executor on a Dask
``LocalCluster`` or on a running Dask scheduler.

:func:`check_workers` refuses more workers than the cores this process may
use: on a machine with c cores, c + 1 processes of this CPU-bound work only
compete for the cores and each costs its own interpreter and loop model.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any

from .errors import InputError, LKMError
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


#: How long a Dask client waits to reach a scheduler [s].
DASK_CONNECT_TIMEOUT = 10.0
#: How long a local cluster may take to start, and to close [s].
CLUSTER_TIMEOUT = 60.0
#: The module that hosts a LocalCluster (``python -m``).
CLUSTER_HOST = "lkm_pin._cluster"
#: A Dask scheduler's address as the command line takes it: tcp://HOST:PORT, HOST a
#: name, an IPv4 address or a bracketed IPv6 one.
_SCHEDULER = re.compile(r"tcp://(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):([0-9]{1,5})")


def check_scheduler(address: object, option: str = "scheduler") -> str:
    """A Dask scheduler address ``tcp://HOST:PORT`` (port 1-65535), else an InputError."""
    match = _SCHEDULER.fullmatch(address) if isinstance(address, str) else None
    if match is None or not 1 <= int(match.group(1)) <= 65535:
        raise InputError(option, address, "a Dask scheduler address tcp://HOST:PORT (PORT 1-65535)")
    return str(address)


def _start_cluster(count: int) -> tuple[subprocess.Popen[bytes], str]:
    """A LocalCluster of ``count`` workers in a process of its own session; its address.

    The host process (:mod:`lkm_pin._cluster`) ignores SIGINT and runs in a
    new session, so a Ctrl-C in the terminal reaches this process alone and
    no worker prints a traceback; it closes the cluster when its standard
    input closes, which also happens when this process dies of SIGKILL. Its
    address comes back on a pipe of its own; the host's and the workers'
    output goes to an unnamed temporary file (nothing they write can fill a
    pipe that nobody reads), whose last line explains a failed start.
    """
    read, write = os.pipe()
    try:
        log = tempfile.TemporaryFile()
        host = subprocess.Popen(
            [sys.executable, "-m", CLUSTER_HOST, str(count), str(write)],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=log,
            pass_fds=(write,),
            start_new_session=True,
        )
    except BaseException:
        os.close(read)
        with contextlib.suppress(NameError):
            log.close()
        raise
    finally:
        os.close(write)
    try:
        text = b""
        deadline = time.monotonic() + CLUSTER_TIMEOUT
        while not text.endswith(b"\n") and time.monotonic() < deadline:
            if not select.select([read], [], [], max(0.0, deadline - time.monotonic()))[0]:
                break
            chunk = os.read(read, 4096)
            if not chunk:  # the host ended before it had a cluster
                break
            text += chunk
        line = text.decode(errors="replace").strip()
        if not line.startswith("address="):
            with contextlib.suppress(OSError):
                os.killpg(host.pid, signal.SIGKILL)  # the host and whatever it started
            host.wait()
            log.seek(0)
            lines = log.read().decode(errors="replace").strip().splitlines()
            words = lines[-1].strip() if lines else "it gave no address in time"
            raise LKMError(f"the Dask LocalCluster of {count} workers did not start: {words}")
    except BaseException:
        _stop_cluster(host)
        raise
    finally:
        os.close(read)
        log.close()
    return host, line.removeprefix("address=")


def _stop_cluster(host: subprocess.Popen[bytes]) -> None:
    """Close a cluster host: its standard input, then wait (kill after CLUSTER_TIMEOUT s)."""
    with contextlib.suppress(Exception):
        if host.stdin is not None:
            host.stdin.close()
    try:
        host.wait(CLUSTER_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(host.pid, signal.SIGKILL)
        host.wait()


def _check_cluster(client: Any, address: str) -> None:
    """A running cluster must have a worker, and the Dask releases of this process."""
    try:
        client.wait_for_workers(1, timeout=DASK_CONNECT_TIMEOUT)
    except Exception:
        raise InputError(
            "scheduler",
            address,
            f"a Dask scheduler with workers (none joined in {DASK_CONNECT_TIMEOUT:g} s)",
        ) from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a mismatch is only a warning to Dask
            client.get_versions(check=True)
    except Exception as exc:
        raise InputError(
            "scheduler",
            address,
            "a cluster running this process's Dask and Python releases "
            f"({' '.join(str(exc).split())[:300]})",
        ) from None


@contextlib.contextmanager
def dask_executor(workers: int | None = None, scheduler: str | None = None) -> Iterator[Executor]:
    """A ``concurrent.futures.Executor`` on Dask: a ``LocalCluster`` or a running scheduler.

    With ``workers``, a ``LocalCluster`` of that many worker processes (one
    thread each: the engine holds the GIL), started in a process of its own
    (see :func:`_start_cluster`) and closed on leaving, its processes with it.
    With ``scheduler`` (``tcp://HOST:PORT``), a client of that cluster; its
    workers are the cluster's and need lkm-pin installed. Dask is the
    ``cluster`` extra: ``pip install -e ".[cluster]"``.

    Raises:
        InputError: For both or neither, a bad count or address, or a
            scheduler that cannot be reached within DASK_CONNECT_TIMEOUT s.
        LKMError: If Dask is not installed, or the local cluster does not start.
    """
    if (workers is None) == (scheduler is None):
        raise InputError(
            "workers", workers, "a worker count, or None with a scheduler address (one of the two)"
        )
    if scheduler is not None:
        check_scheduler(scheduler)
    count = None if workers is None else check_workers(workers)
    try:
        from distributed import Client
    except ImportError:
        raise LKMError(
            'Dask is not installed; it is the cluster extra: pip install -e ".[cluster]"'
        ) from None
    host = None
    try:
        if count is not None:
            host, address = _start_cluster(count)
        else:
            address = str(scheduler)
        try:
            client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
        except Exception as exc:  # refused, timed out, not a Dask scheduler
            raise InputError(
                "scheduler",
                address,
                f"the address of a running Dask scheduler (none answered in "
                f"{DASK_CONNECT_TIMEOUT:g} s: {' '.join(str(exc).split())})",
            ) from None
        try:
            if count is None:
                _check_cluster(client, address)
            yield client.get_executor()
        finally:
            with contextlib.suppress(Exception):
                client.close()
    finally:
        if host is not None:
            _stop_cluster(host)

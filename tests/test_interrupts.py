"""Signals, worker processes and partial files, tried on real processes.

* Pool workers die with their parent, whatever signal killed it.
* Ctrl-C (and SIGTERM) stop a command within about a second, with one line on
  stderr, the documented status, and the work finished so far kept.
* ``lkm view`` interrupted at any moment of its start-up exits 0 and leaves no
  server behind.
* A write that fails part way (a file-size limit) leaves the old file as it
  was and no partial file.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from lkm_pin.cli.contract import EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_USAGE
from lkm_pin.paper import paper_manipulator

#: Generous bounds: these tests must pass on a loaded two-core machine.
START_TIMEOUT = 90.0
STOP_TIMEOUT = 10.0


def _lkm(*args: str) -> list[str]:
    return [sys.executable, "-m", "lkm_pin.cli", *args]


def _children(pid: int) -> list[int]:
    found: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(condition: Callable[[], bool], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


class _Reader:
    """Collects a pipe's text in a thread, so that a test can wait for a word."""

    def __init__(self, stream) -> None:  # type: ignore[no-untyped-def]
        self.text = ""
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:  # type: ignore[no-untyped-def]
        for chunk in iter(lambda: stream.read(1), ""):
            self.text += chunk

    def join(self) -> str:
        self._thread.join(STOP_TIMEOUT)
        return self.text


def _start(args: list[str], cwd: Path) -> tuple[subprocess.Popen[str], _Reader, _Reader]:
    process = subprocess.Popen(
        args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    return process, _Reader(process.stdout), _Reader(process.stderr)


def _in_main(pid: int) -> bool:
    """Whether ``lkm``'s main() runs: it handles SIGTERM (the interpreter does not).

    A Ctrl-C in the interpreter's own start-up, before any line of lkm-pin
    runs, ends any Python program with the interpreter's traceback; the tests
    interrupt from the first moment lkm-pin can handle it.
    """
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(mask, 16) >> (signal.SIGTERM - 1) & 1)


def _workers(pid: int) -> list[int]:
    """The pool workers of an ``lkm`` process: its children running the same program."""
    own = Path(f"/proc/{pid}/cmdline").read_bytes()
    out = []
    for child in _children(pid):
        try:
            if Path(f"/proc/{child}/cmdline").read_bytes() == own:
                out.append(child)
        except OSError:
            pass
    return out


def _stderr_lines(text: str) -> list[str]:
    """Lines as a terminal shows them (a progress bar redraws its line with \\r)."""
    return [line.rsplit("\r", 1)[-1] for line in text.strip().splitlines() if line.strip()]


@pytest.mark.parametrize("number", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_die_with_their_parent(tmp_path, number):
    """Kill -KILL or -TERM of `lkm workspace --workers 2`: no worker survives it."""
    process, out, err = _start(_lkm("workspace", "--samples", "20000", "--workers", "2"), tmp_path)
    try:
        # while the workers sample (the progress bar shows the first finished chunk)
        assert _wait_for(lambda: "sampling [" in err.text, START_TIMEOUT), err.text
        workers = _workers(process.pid)
        assert len(workers) == 2
        os.kill(process.pid, number)
        process.wait(STOP_TIMEOUT)
        assert _wait_for(lambda: not any(_alive(w) for w in workers), STOP_TIMEOUT)
    finally:
        process.kill()
        process.wait()
    if number == signal.SIGTERM:  # handled: as Ctrl-C, with its own status
        assert process.returncode == EXIT_TERMINATED
        lines = _stderr_lines(err.join())
        assert "Traceback" not in err.text
        assert lines[-1].startswith("lkm workspace: terminated (SIGTERM) after"), lines
        assert "samples of the active angles" in out.join()
    else:
        assert process.returncode == -signal.SIGKILL


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_stops_a_workspace_run_at_once_and_keeps_the_samples_done(tmp_path, workers):
    process, out, err = _start(
        _lkm("workspace", "--samples", "20000", "--workers", str(workers)), tmp_path
    )
    try:
        # the progress bar shows the first finished chunk
        assert _wait_for(lambda: "sampling [" in err.text, START_TIMEOUT), err.text
        pool = _workers(process.pid)
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        process.wait(STOP_TIMEOUT)
        took = time.monotonic() - sent
    finally:
        process.kill()
        process.wait()
    assert process.returncode == EXIT_INTERRUPTED
    assert took < STOP_TIMEOUT  # about a second when the machine is idle
    assert not any(_alive(w) for w in pool)
    lines = _stderr_lines(err.join())
    assert "Traceback" not in err.text
    last = lines[-1]
    assert last.startswith("lkm workspace: interrupted after ") and last.endswith(
        "of 20000 samples (the figures above are of those)"
    ), lines
    done = int(last.split("after ")[1].split()[0])
    assert 0 < done < 20000
    assert f"{done} samples of the active angles" in out.join()


def test_ctrl_c_in_track_writes_the_rows_tracked_so_far(tmp_path):
    rows = 400_000
    target = tmp_path / "rows.csv"
    target.write_text("the previous contents\n")
    process, _, err = _start(
        _lkm(
            "track",
            "--path",
            "line",
            "--to",
            "0.2",
            "0.1",
            "0",
            "0",
            "0",
            "0",
            "--rows",
            str(rows),
            "-o",
            str(target),
        ),
        tmp_path,
    )
    try:
        assert _wait_for(lambda: "tracking [" in err.text, START_TIMEOUT), err.text
        process.send_signal(signal.SIGINT)
        process.wait(STOP_TIMEOUT)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == EXIT_INTERRUPTED
    lines = _stderr_lines(err.join())
    assert "Traceback" not in err.text
    assert lines[-1].startswith("lkm track: interrupted after "), lines
    done = int(lines[-1].split("after ")[1].split()[0])
    assert lines[-1].endswith(f"of {rows} path rows; wrote {done} configurations to {target}")
    table = np.loadtxt(target, delimiter=",", skiprows=1, ndmin=2)
    assert 1 < done < rows and table.shape == (done, 12)
    # the rows kept are closed configurations on the line of actives
    robot = paper_manipulator()
    line = np.linspace(0.0, 1.0, rows)[:done, None] * np.array([0.2, 0.1, 0, 0, 0, 0])
    assert np.abs(table[:, robot.active_columns] - line).max() < 1e-12
    assert max(robot.closure_error_norm(q) for q in table[-3:]) < 1e-8


def _servers_of(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            words = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"lkm_pin.view.meshcat_server" in words and str(pid).encode() in words:
            found.append(int(entry.name))
    return [p for p in found if _alive(p)]


@pytest.mark.parametrize("delay", [0.0, 0.4, 1.2, 2.5, "served"])
def test_view_interrupted_at_any_moment_exits_0_and_leaves_no_server(tmp_path, delay):
    """Ctrl-C is how `lkm view` stops, wherever it lands in its start-up or serving."""
    process, out, err = _start(_lkm("view", "--animate", "--rows", "20"), tmp_path)
    try:
        if delay == "served":
            assert _wait_for(lambda: "Ctrl-C to stop" in out.text, START_TIMEOUT), err.text
        else:
            assert _wait_for(lambda: _in_main(process.pid), START_TIMEOUT)
            time.sleep(float(delay))
        process.send_signal(signal.SIGINT)
        process.wait(START_TIMEOUT)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 0, err.join()
    assert err.join().strip() == ""
    assert _wait_for(lambda: not _servers_of(process.pid), STOP_TIMEOUT)


@pytest.mark.parametrize("delay", [0.0, 0.3, 0.8])
def test_ctrl_c_during_start_up_is_one_line_and_status_130(tmp_path, delay):
    """Wherever it lands (imports, parsing, the knot's build), no traceback."""
    process, _, err = _start(_lkm("info", "--knot", "trefoil_48"), tmp_path)
    try:
        assert _wait_for(lambda: _in_main(process.pid), START_TIMEOUT)
        time.sleep(delay)
        process.send_signal(signal.SIGINT)
        process.wait(START_TIMEOUT)
    finally:
        process.kill()
        process.wait()
    text = err.join()
    if process.returncode == 0:  # it finished before the signal came
        assert text == ""
        return
    assert process.returncode == EXIT_INTERRUPTED, text
    assert text.strip() == "lkm info: interrupted"


def _limited(size: int) -> Callable[[], None]:
    def limit() -> None:  # in the child: writes beyond size fail (Python ignores SIGXFSZ)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    return limit


@pytest.mark.parametrize(
    ("name", "args", "limit"),
    [
        ("rows.csv", ["track", "--rows", "401", "-o", "{}"], 20_000),
        ("rows.json", ["track", "--rows", "401", "--format", "json", "-o", "{}"], 20_000),
        ("knot.urdf", ["urdf", "-o", "{}"], 4_000),
        ("plot.png", ["workspace", "--samples", "40", "--plot", "{}"], 10_000),
    ],
)
def test_a_write_failing_part_way_keeps_the_old_file_and_leaves_no_partial_one(
    tmp_path, name, args, limit
):
    target = tmp_path / name
    target.write_text("the previous contents\n")
    done = subprocess.run(
        _lkm(*(a.format(target) for a in args)),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        preexec_fn=_limited(limit),
        check=False,
    )
    assert done.returncode == EXIT_USAGE, done.stderr
    lines = _stderr_lines(done.stderr)
    assert "Traceback" not in done.stderr
    assert "File too large" in lines[-1], lines
    assert target.read_text() == "the previous contents\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_save_urdf_failing_part_way_keeps_the_old_file(tmp_path):
    target = tmp_path / "knot.urdf"
    target.write_text("old\n")
    code = (
        "import sys; from lkm_pin.paper import paper_manipulator\n"
        "from lkm_pin import InputError\n"
        f"try: paper_manipulator().save_urdf({str(target)!r})\n"
        "except InputError as e: print(e); sys.exit(7)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=_limited(4_000),
        check=False,
    )
    assert done.returncode == 7, done.stderr
    assert "File too large" in done.stdout
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["knot.urdf"]


def test_files_are_written_whole_when_nothing_fails(tmp_path):
    """The same paths succeed without the limit (so the test above can fail)."""
    target = tmp_path / "rows.csv"
    target.write_text("old\n")
    done = subprocess.run(
        _lkm("track", "--rows", "401", "-o", str(target)),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert len(target.read_text().splitlines()) == 402
    assert [p.name for p in tmp_path.iterdir()] == ["rows.csv"]

"""Lkm view --control, run as a real process: the page's JSON interface, Ctrl-C, conflicts."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import urllib.request

import numpy as np
import pytest
from test_interrupts import _Reader as _PipeReader
from test_interrupts import _wait_for

from lkm_pin.cli import main
from lkm_pin.cli.contract import EXIT_USAGE
from lkm_pin.paper import paper_manipulator

#: Generous bounds: these tests must pass on a loaded two-core machine.
START_TIMEOUT = 90.0
STOP_TIMEOUT = 10.0


def _lkm(*args: str) -> list[str]:
    return [sys.executable, "-m", "lkm_pin.cli", *args]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _accepts(port: int) -> bool:
    """Whether something listens on 127.0.0.1:port."""
    with socket.socket() as probe:
        probe.settimeout(1.0)
        return probe.connect_ex(("127.0.0.1", port)) == 0


class _Reader(_PipeReader):
    """A pipe's text, collected in a thread (test_interrupts), and its lines."""

    def line(self, prefix: str) -> str | None:
        return next((x for x in self.text.splitlines() if x.startswith(prefix)), None)


def _request(url: str, body: object | None = None) -> tuple[int, dict]:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, method="GET" if body is None else "POST")
    if body is not None:
        request.add_header("Content-Type", "application/json")
    with urllib.request.urlopen(request, timeout=30) as answer:
        return answer.status, json.loads(answer.read())


def _serve_control(*options: str):  # type: ignore[no-untyped-def]
    """Start lkm view --control on a free port; the process, its port, stdout and stderr."""
    port = _free_port()
    process = subprocess.Popen(
        _lkm("view", "--control", "--port", str(port), *options),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    return process, port, _Reader(process.stdout), _Reader(process.stderr)


def _stop(process: subprocess.Popen, port: int, err: _Reader) -> None:
    """Ctrl-C: exit 0 within STOP_TIMEOUT, nothing on stderr, the port closed."""
    process.send_signal(signal.SIGINT)
    assert process.wait(STOP_TIMEOUT) == 0, err.join()
    assert "Traceback" not in err.join(), err.text
    assert err.text.strip() == ""
    assert _wait_for(lambda: not _accepts(port), STOP_TIMEOUT), "the server outlived lkm view"


def test_control_page_moves_the_loop_and_ctrl_c_stops_it():
    """The URLs are printed, the JSON interface moves the loop, Ctrl-C exits 0, no server left."""
    process, port, out, err = _serve_control()
    try:
        assert _wait_for(lambda: "Ctrl-C to stop" in out.text, START_TIMEOUT), err.text
        url = out.line("Control page at ").removeprefix("Control page at ")
        assert url == f"http://127.0.0.1:{port}/control"
        assert out.line("Meshcat scene at ") == f"Meshcat scene at http://127.0.0.1:{port}/static/"
        status, state = _request(f"{url}/state")
        assert status == 200 and len(state["configuration"]) == 12 and state["moves"] == 0
        status, moved = _request(f"{url}/active", {"angles": [0.05, 0, 0, 0, 0, 0]})
        assert status == 200 and moved["stopped"] is None
        assert abs(moved["configuration"][0] - 0.05) <= 1e-12
        _stop(process, port, err)
    finally:
        process.kill()
        process.wait()
        process.stdout.close()
        process.stderr.close()
    assert out.join().splitlines()[-1] == "Ctrl-C to stop"


def test_control_starts_from_q():
    """--q with --control: the page starts from that closed configuration."""
    robot = paper_manipulator()
    q = robot.track(np.array([[0.0] * 6, [0.1, -0.05, 0.0, 0.0, 0.02, 0.0]]))[-1]
    process, port, out, err = _serve_control("--q", *(repr(float(x)) for x in q))
    try:
        assert _wait_for(lambda: "Ctrl-C to stop" in out.text, START_TIMEOUT), err.text
        url = out.line("Control page at ").removeprefix("Control page at ")
        _, state = _request(f"{url}/state")
        np.testing.assert_allclose(state["configuration"], q, rtol=0, atol=1e-12)
        _stop(process, port, err)
    finally:
        process.kill()
        process.wait()
        process.stdout.close()
        process.stderr.close()


def test_control_with_animate_is_one_line_and_status_2():
    """--control --animate: a usage error naming both, from a real process, no server."""
    done = subprocess.run(
        _lkm("view", "--control", "--animate"),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == EXIT_USAGE
    assert done.stdout == ""
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("lkm view: error: argument --")
    assert "--control" in done.stderr and "--animate" in done.stderr


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--control", "--twist", *["1"] * 6], "argument --twist: not allowed with"),
        (["--control", "--zmq-url", "tcp://127.0.0.1:1"], "argument --zmq-url: not allowed with"),
        (["--no-interference"], "argument --no-interference: only with --control"),
    ],
)
def test_options_that_cannot_go_with_control_are_refused(argv, named, capsys):
    """Options --control cannot honour (or that need it) are one-line usage errors."""
    assert main(["view", *argv]) == EXIT_USAGE
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], lines

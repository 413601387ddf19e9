"""``lkm actuation``: the ranking as text, CSV and plot; Dask; Ctrl-C and killed processes.

The rows the command writes are compared with the library's (the library's
figures are checked against independent derivations in test_actuation.py).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from test_interrupts import (
    START_TIMEOUT,
    STOP_TIMEOUT,
    _alive,
    _children,
    _Reader,
    _stderr_lines,
    _wait_for,
)

import lkm_pin
from lkm_pin.analysis.actuation import arguments_key, read_rows
from lkm_pin.cli import main
from lkm_pin.cli.contract import EXIT_INTERRUPTED, EXIT_STOPPED, EXIT_USAGE

SETS = ["ABCJKL", "ABHIKL", "BDFHJL"]


def _body(path: Path) -> str:
    """A ranking file without its first line (which names the package version)."""
    return path.read_text().split("\n", 1)[1]


def _rows_in(path: Path, samples: int):
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    return read_rows(path, arguments_key(robot.loop, samples, 0.3, 0))


def test_actuation_prints_the_ranking_and_writes_the_csv_and_the_plot(tmp_path, capsys):
    csv, png = tmp_path / "ranking.csv", tmp_path / "ranking.png"
    argv = ["actuation", "--sets", ",".join(SETS[:2]), SETS[2], "--samples", "12"]
    assert main([*argv, "-o", str(csv), "--plot", str(png)]) == 0
    captured = capsys.readouterr()
    out = captured.out.splitlines()
    assert out[0] == (
        "trefoil: 3 active sets (the sets given; 924 candidates), 12 workspace samples each "
        "within +-0.3 rad of home, interference checked"
    )
    assert out[1].startswith("score = (hull_volume / L^3) / (condition * dexterity), L = 150")
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    expected = lkm_pin.actuation.rank(robot, samples=12, sets=SETS, progress=False)
    assert _rows_in(csv, 12) == [
        r.__class__(**{**r.__dict__, "rank": 0, "pareto": False}) for r in expected.rows
    ]
    paper = expected.row("ABCJKL")
    assert f"ABCJKL ranks {paper.rank} of 3: score {paper.score:.4g}," in captured.out
    assert "3 sets evaluated in this process in " in captured.out
    assert f"wrote {csv}" in out and f"wrote {png}" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "ranking [" in captured.err and "3/3" in captured.err
    # the same command again takes every row from the file
    assert main([*argv, "-o", str(csv), "--no-progress"]) == 0
    again = capsys.readouterr()
    assert "0 sets evaluated in this process" in again.out and "3 taken from" in again.out
    assert again.err == ""


def test_workers_and_a_scheduler_write_the_rows_of_a_serial_run(tmp_path, capsys):
    from distributed import LocalCluster

    argv = ["actuation", "--sets", *SETS, "--samples", "12", "--no-progress", "-o"]
    assert main([*argv, str(tmp_path / "serial.csv")]) == 0
    assert main([*argv, str(tmp_path / "local.csv"), "--workers", "2"]) == 0
    assert "on a Dask LocalCluster of 2 worker processes" in capsys.readouterr().out
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        address = cluster.scheduler_address
        assert main([*argv, str(tmp_path / "remote.csv"), "--scheduler", address]) == 0
    assert f"on the Dask cluster at {address}" in capsys.readouterr().out
    serial = _body(tmp_path / "serial.csv")
    assert _body(tmp_path / "local.csv") == serial
    assert _body(tmp_path / "remote.csv") == serial


def _descendants(pid: int) -> list[int]:
    found, todo = [], [pid]
    while todo:
        for child in _children(todo.pop()):
            found.append(child)
            todo.append(child)
    return found


def _start(argv: list[str], cwd: Path):
    process = subprocess.Popen(
        [sys.executable, "-m", "lkm_pin.cli", *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )
    return process, _Reader(process.stdout), _Reader(process.stderr)


#: A sweep long enough to interrupt: about 25 admissible sets of 0.7 s each, on 2 workers.
LONG = ["actuation", "--draw", "30", "--samples", "200", "--workers", "2", "-o", "ranking.csv"]


def test_ctrl_c_keeps_a_whole_file_and_the_same_command_continues(tmp_path, capsys, monkeypatch):
    process, out, err = _start(LONG, tmp_path)
    csv = tmp_path / "ranking.csv"
    try:
        assert _wait_for(lambda: csv.exists() and len(_rows_in(csv, 200)) >= 2, START_TIMEOUT)
        tree = _descendants(process.pid)
        assert len(tree) >= 3  # the cluster's host and its two workers
        os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C in a terminal sends
        process.wait(STOP_TIMEOUT * 3)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == EXIT_INTERRUPTED
    assert _wait_for(lambda: not any(_alive(p) for p in tree), STOP_TIMEOUT)
    assert "Traceback" not in err.join()
    last = _stderr_lines(err.text)[-1]
    assert last.startswith("lkm actuation: interrupted after ") and last.endswith(
        "sets; they are in ranking.csv (the same command continues)"
    ), last
    done = int(last.split("after ")[1].split()[0])
    rows = _rows_in(csv, 200)
    assert len(rows) == done >= 2
    assert f"{done} of" in csv.read_text().splitlines()[2]
    assert f"{done} sets evaluated on a Dask LocalCluster" in out.join()
    # the rerun takes the rows done and evaluates the rest; the file is an uninterrupted one's
    monkeypatch.chdir(tmp_path)
    assert main([*LONG, "--no-progress"]) == 0
    assert f"{done} taken from ranking.csv" in capsys.readouterr().out
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    whole = tmp_path / "whole.csv"
    lkm_pin.actuation.rank(robot, samples=200, draw=30, output=whole, progress=False)
    assert _body(csv) == _body(whole)


def test_a_killed_lkm_leaves_no_cluster_behind_and_its_file_continues(
    tmp_path, capsys, monkeypatch
):
    process, _, _ = _start(LONG, tmp_path)
    csv = tmp_path / "ranking.csv"
    try:
        assert _wait_for(lambda: csv.exists() and len(_rows_in(csv, 200)) >= 1, START_TIMEOUT)
        tree = _descendants(process.pid)
        assert len(tree) >= 3
        os.kill(process.pid, signal.SIGKILL)  # no handler runs: the host sees its stdin close
        process.wait(STOP_TIMEOUT)
    finally:
        process.kill()
        process.wait()
    assert _wait_for(lambda: not any(_alive(p) for p in tree), STOP_TIMEOUT * 3)
    done = len(_rows_in(csv, 200))  # the rows appended before the kill, each whole
    assert done >= 1 and "in progress" in csv.read_text().splitlines()[2]
    monkeypatch.chdir(tmp_path)
    assert main([*LONG[:-4], "-o", "ranking.csv", "--no-progress"]) == 0  # now serially
    assert f"{done} taken from ranking.csv" in capsys.readouterr().out
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    whole = tmp_path / "whole.csv"
    lkm_pin.actuation.rank(robot, samples=200, draw=30, output=whole, progress=False)
    assert _body(csv) == _body(whole)  # the file of an uninterrupted run


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--workers", "0"], "--workers: got 0"),
        (["--workers", "99"], "at most"),
        (["--scheduler", "localhost:8786"], "tcp://HOST:PORT"),
        (["--sets", "ABCDEF"], "ABCDEF.*singular"),
        (["--sets", "ABCJ"], "6 distinct joints"),
        (["--knot", "trefoil_48"], "at most 3003 candidate.*--sets, --draw"),
        (["--knot", "unknot"], "rank 3 < 6 there"),
        (["--knot", "trefoil_grid"], "rank 3 < 6 there"),
        (["--draw", "5000"], "--draw: got 5000; expected at most 3003 candidate sets"),
        (["--scheduler", "tls://127.0.0.1:8786"], "tcp://HOST:PORT"),
        (["--scheduler", "tcp://127.0.0.1:99999"], "PORT 1-65535"),
        (["-o", "ranking.txt"], r"\.csv"),
        (["--plot", "ranking.gif"], r"\.png"),
        (["--top", "0"], "--top"),
        (["--range", "4"], r"--range: got 4.0; expected a half-width in \(0, pi\]"),
        (["--draw", "3", "--sets", "ABCJKL"], "not allowed with"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "not allowed with"),
    ],
)
def test_bad_options_get_one_line_and_status_2(argv, match, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["actuation", "--samples", "4", *argv]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("lkm actuation: error: ")
    import re

    assert re.search(match, err), err
    assert list(tmp_path.iterdir()) == []


def test_an_unreachable_scheduler_is_one_line(capsys, monkeypatch):
    monkeypatch.setattr("lkm_pin.workers.DASK_CONNECT_TIMEOUT", 1.0)
    argv = ["actuation", "--sets", "ABCJKL", "--samples", "4", "--scheduler", "tcp://127.0.0.1:9"]
    assert main(argv) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert err.startswith("lkm actuation: error: invalid scheduler: got 'tcp://127.0.0.1:9'")
    assert "none answered in 1 s" in err and "\n" not in err


def test_a_file_of_other_arguments_is_left_as_it_is(tmp_path, capsys):
    csv = tmp_path / "ranking.csv"
    assert main(["actuation", "--sets", "ABCJKL", "--samples", "6", "-o", str(csv)]) == 0
    before = csv.read_bytes()
    assert main(["actuation", "--sets", "ABCJKL", "--samples", "7", "-o", str(csv)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "same arguments, or a new file (it holds samples=6)" in err
    assert csv.read_bytes() == before


def test_a_worker_of_other_releases_stops_the_sweep_with_status_3(tmp_path, capsys, monkeypatch):
    from lkm_pin.analysis import actuation

    monkeypatch.setitem(actuation.VERSIONS, "pinocchio", "0.0.0")  # this process only
    csv = tmp_path / "ranking.csv"
    argv = ["actuation", "--sets", *SETS, "--samples", "6", "--workers", "1", "-o", str(csv)]
    assert main([*argv, "--no-progress"]) == EXIT_STOPPED
    captured = capsys.readouterr()
    (line,) = captured.err.strip().splitlines()
    assert line.startswith("lkm actuation: the sweep stopped after 0 of 3 sets: set ")
    assert "a worker runs" in line and f"they are in {csv} (run again to continue)" in line
    assert "0 of 3 evaluated, ranked" in csv.read_text()


def test_a_scheduler_without_workers_is_refused_in_one_line(capsys, monkeypatch):
    from distributed import LocalCluster

    monkeypatch.setattr("lkm_pin.workers.DASK_CONNECT_TIMEOUT", 1.0)
    with LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cluster:
        argv = ["actuation", "--sets", "ABCJKL", "--samples", "4"]
        assert main([*argv, "--scheduler", cluster.scheduler_address]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert err.endswith("expected a Dask scheduler with workers (none joined in 1 s)"), err
    assert "\n" not in err


def test_a_cluster_of_other_dask_releases_is_refused_in_one_line(capsys, monkeypatch):
    """Dask only warns about mismatched releases (distributed's versions check); lkm refuses."""
    import warnings

    from distributed import Client, LocalCluster

    def mismatched(self, check=False, packages=None):
        text = "Mismatched versions found\n\n| Package | Client | Scheduler |"
        warnings.warn(text, UserWarning, stacklevel=2)
        return {}

    monkeypatch.setattr(Client, "get_versions", mismatched)
    with LocalCluster(n_workers=1, processes=True, dashboard_address=None) as cluster:
        argv = ["actuation", "--sets", "ABCJKL", "--samples", "4"]
        assert main([*argv, "--scheduler", cluster.scheduler_address]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert "expected a cluster running this process's Dask and Python releases" in err
    assert "Mismatched versions found" in err and "\n" not in err

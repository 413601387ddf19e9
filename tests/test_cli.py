"""The lkm command line, run in-process through main(argv)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lkm_pin
from lkm_pin.cli import main
from lkm_pin.cli.commands import PROGRESS_ROWS
from lkm_pin.view import find_chromium
from reference import paper_jacobian


def test_report_prints_cases_and_marks_the_one_disagreement(capsys):
    """Lkm report shows Cases 1-3 side by side and flags only Case 3's pitch."""
    assert main(["report"]) == 0
    out = capsys.readouterr().out
    for number in (1, 2, 3):
        assert f"Case {number}" in out
    assert out.count("DISAGREES") == 1
    assert "11 of 12 printed figures agree" in out
    assert "6.34146" in out and "h ~ 65" in out


def test_rates_prints_passive_rates_and_twist(capsys):
    """Lkm rates 1 2 3 4 5 6 prints the Case 3 passive rates and screw."""
    assert main(["rates", "1", "2", "3", "4", "5", "6"]) == 0
    out = capsys.readouterr().out
    assert "[-6.5, 2, -10.5, 1.5, -9, 1.5]" in out
    assert "kind screw" in out


def test_urdf_writes_a_loadable_file(tmp_path, capsys):
    """Lkm urdf -o FILE writes a URDF that load_urdf turns back into the manipulator."""
    path = tmp_path / "t.urdf"
    assert main(["urdf", "--cut", "L", "-o", str(path)]) == 0
    robot = lkm_pin.load_urdf(path)
    assert robot.cut == "L"
    assert np.linalg.matrix_rank(robot.loop_jacobian()) == 6


def test_info_reads_a_urdf_file(tmp_path, capsys, paper_robot):
    """Lkm info --urdf-file FILE reports mobility and the admissible-set count."""
    path = paper_robot.save_urdf(tmp_path / "t.urdf")
    assert main(["info", "--urdf-file", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Grubler-Kutzbach 6, instantaneous 6" in out
    assert "748 of the 924" in out


def test_info_prints_the_loop_jacobian_of_eq_7(capsys):
    """Lkm info prints Eq. 7's loop Jacobian of the paper's trefoil, with no -0 noise."""
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    lines = out.split("rows (w; v_O):\n")[1].split("]]")[0] + "]]"
    assert "-0." not in lines
    printed = np.array([[float(x) for x in row.strip(" []").split()] for row in lines.splitlines()])
    np.testing.assert_allclose(printed, paper_jacobian(150, 100, 50), rtol=0, atol=1e-6)
    assert "Grubler-Kutzbach 6, instantaneous 6" in out


def test_bad_input_exits_2_with_the_reason(capsys):
    """Lengths that do not close give exit status 2 and the closure condition."""
    assert main(["rates", "1", "1", "1", "1", "1", "1", "--c", "60"]) == 2
    assert "a + c = 2 b" in capsys.readouterr().err


def test_wrong_number_of_rates_exits_2(capsys):
    """Five rates for six active joints is reported, not crashed on."""
    assert main(["rates", "1", "2", "3", "4", "5"]) == 2
    assert "6 finite rates" in capsys.readouterr().err


def test_solve_prints_a_closed_configuration(capsys):
    """Lkm solve prints all twelve angles and a closure error below 1e-10."""
    assert main(["solve", "0.1", "0", "-0.1", "0.05", "0", "0.1"]) == 0
    out = capsys.readouterr().out
    values = dict(item.split("=") for item in out.splitlines()[1].split())
    q = np.array([float(values[x]) for x in "ABCDEFGHIJKL"])
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    assert np.linalg.norm(robot.closure_error(q)) < 1e-8  # printed to 12 decimals
    assert "closure error" in out and "iterations" in out


@pytest.mark.parametrize("command", [["modes"], ["solve", "--modes"]])
def test_modes_lists_every_mode(command, capsys):
    """Lkm modes prints each mode with its figures, and says the count is complete."""
    assert main([*command, "0", "0", "0", "0", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 assembly modes of 16 complex solutions of the passive chain\n")
    assert "complete: Raghavan-Roth" in out and "mode 1:" in out and "mode 2:" in out
    assert out.count("closure error") == 2 and out.count("within limits") == 2
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    for line in (x for x in out.splitlines() if x.startswith("mode ")):
        q = np.array([float(w.split("=")[1]) for w in line.split(":", 1)[1].split()])
        assert np.linalg.norm(robot.closure_error(q)) < 1e-8  # printed to 12 decimals


def test_track_writes_csv_that_closes(tmp_path, capsys):
    """Lkm track writes one closed configuration per path row, with a header of labels."""
    path = tmp_path / "q.csv"
    assert main(["track", "--rows", "50", "-o", str(path)]) == 0
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join("ABCDEFGHIJKL")
    Q = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    assert Q.shape == (50, 12)
    robot = lkm_pin.KnotManipulator(lkm_pin.trefoil())
    assert max(robot.closure_error_norm(q) for q in Q) < 1e-9


def test_track_reads_a_path_file_and_writes_json(tmp_path, capsys):
    """A CSV path file in, JSON out; rows are the file's."""
    source = tmp_path / "path.csv"
    rows = np.linspace(0, 1, 20)[:, None] * np.array([0.05, 0, 0, 0, 0, -0.05])
    source.write_text("A,B,C,J,K,L\n" + "\n".join(",".join(map(str, r)) for r in rows))
    assert main(["track", "--path", str(source), "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    Q = np.array(data["configurations"])
    np.testing.assert_allclose(Q[:, [0, 1, 2, 9, 10, 11]], rows)


def test_track_shows_progress_for_long_paths(tmp_path, capsys):
    """Paths of PROGRESS_ROWS rows or more show a progress bar on stderr."""
    assert main(["track", "--rows", str(PROGRESS_ROWS), "-o", str(tmp_path / "q.csv")]) == 0
    err = capsys.readouterr().err
    assert f"{PROGRESS_ROWS - 1}/{PROGRESS_ROWS - 1}" in err and "#" in err


def test_track_into_a_collision_exits_3_with_the_rows_so_far(capsys):
    """A path on which two links would collide exits 3, says which, and keeps the rows."""
    argv = [
        "track",
        "--path",
        "line",
        "--to",
        "0.3",
        "-0.2",
        "0.25",
        "0.1",
        "-0.3",
        "0.2",
        "--rows",
        "50",
    ]
    assert main(argv) == 3
    captured = capsys.readouterr()
    assert "links GH and KL would touch" in captured.err
    assert 20 < len(captured.out.splitlines()) - 1 < 50


def test_bad_path_name_exits_2(capsys):
    """An unknown path name is refused with the valid choices."""
    assert main(["track", "--path", "nowhere"]) == 2
    assert "'demo', 'line'" in capsys.readouterr().err


def test_singular_report(capsys):
    """Lkm singular prints singular values, determinant and the admissible sets."""
    assert main(["singular"]) == 0
    out = capsys.readouterr().out
    assert "det J_p = -1e+06" in out and "admissible active sets here: 748" in out


def _servers_of(pid: int) -> list[str]:
    """Command lines of Meshcat servers started by process pid that are still alive."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().split()[2]
        except OSError:
            continue
        server = "lkm_pin.view.meshcat_server" in command
        if server and f"--parent {pid}" in command and state != "Z":
            found.append(command)
    return found


def test_view_serves_until_interrupted_and_leaves_no_server():
    """Lkm view prints the URL, serves, and on Ctrl-C exits 0 with its server gone."""
    process = subprocess.Popen(
        [sys.executable, "-m", "lkm_pin.cli", "view", "--animate", "--rows", "20"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        first = process.stdout.readline()
        assert first.startswith("Meshcat scene at http://127.0.0.1:")
        assert _servers_of(process.pid)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 0
    finally:
        process.kill()
        process.stdout.close()
    deadline = time.monotonic() + 10
    while _servers_of(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _servers_of(process.pid)


def test_view_on_a_port_in_use_exits_2(capsys):
    """Lkm view --port P with P taken reports the port and exits 2."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", "--port", str(port)]) == 2
    assert f"port {port}" in capsys.readouterr().err


def test_snapshot_writes_a_png(tmp_path, capsys):
    """Lkm snapshot FILE.png writes a picture with the red active joints in it."""
    try:
        find_chromium()
    except lkm_pin.ViewerError as exc:
        if os.environ.get("LKM_REQUIRE_BROWSER") == "1":
            raise
        pytest.skip(f"no Chromium: {exc}")
    from PIL import Image

    out = tmp_path / "s.png"
    assert main(["snapshot", str(out), "--width", "640", "--height", "480"]) == 0
    image = np.asarray(Image.open(out).convert("RGB"), dtype=int)
    red = (image[..., 0] > 150) & (image[..., 1] < 90) & (image[..., 2] < 90)
    assert image.shape == (480, 640, 3) and red.sum() > 50


def test_knots_lists_the_catalogue(capsys):
    """Lkm knots shows every entry with its sticks, type and mobility."""
    assert main(["knots"]) == 0
    out = capsys.readouterr().out
    assert "figure_eight" in out and "4_1" in out and "8 / 8" in out
    assert "3_1 (left)" in out and "3_1 (right)" in out


def test_identify_reads_vertices(tmp_path, capsys):
    """Lkm identify FILE.csv names the figure-eight and its mobility."""
    from lkm_pin.knots.catalog import FIGURE_EIGHT_POINTS

    path = tmp_path / "f8.csv"
    path.write_text("x,y,z\n" + "\n".join(",".join(map(str, p)) for p in FIGURE_EIGHT_POINTS))
    assert main(["identify", str(path)]) == 0
    out = capsys.readouterr().out
    assert "4_1" in out and "mobility 8" in out


def test_urdf_of_a_catalogue_knot(tmp_path):
    """Lkm urdf --knot NAME writes a loadable URDF of that knot."""
    path = tmp_path / "k.urdf"
    assert main(["urdf", "--knot", "figure_eight", "-o", str(path)]) == 0
    assert lkm_pin.load_urdf(path).n == 14
    assert main(["urdf", "--knot", "nonesuch"]) == 2


def test_workspace_command_prints_and_plots(tmp_path, capsys):
    """Lkm workspace prints the summary and writes the plot."""
    plot = tmp_path / "ws.png"
    argv = ["workspace", "--samples", "20", "--range", "0.2", "--plot", str(plot), "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "20 samples" in out and "convex hull volume" in out and plot.is_file()


@pytest.mark.parametrize(
    "argv",
    [
        ["modes", "0", "0", "0", "0", "0"],
        ["track", "-o", "/nonexistent/dir/q.csv"],
        ["workspace", "--plot", "/nonexistent/dir/w.png", "--samples", "5"],
        ["view", "--port", "99999"],
        ["snapshot", "/nonexistent/dir/s.png"],
    ],
)
def test_bad_command_lines_exit_2(argv, capsys):
    """Bad options and unwritable outputs give the package's error and exit status 2."""
    assert main(argv) == 2
    assert "error: invalid" in capsys.readouterr().err


def test_binary_files_are_refused(tmp_path, capsys):
    """A binary file given as a path or a URDF is refused with a message, not a traceback."""
    junk = tmp_path / "junk.csv"
    junk.write_bytes(bytes(range(256)))
    assert main(["track", "--path", str(junk)]) == 2
    assert main(["urdf", "--urdf-file", str(junk)]) == 2
    assert "not a text" in capsys.readouterr().err


COMMITTED_URDF = str(Path(__file__).resolve().parents[1] / "urdf" / "trefoil_lkm.urdf")


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["info", "--urdf-file", COMMITTED_URDF, "--a", "160"], "--a"),
        (["info", "--urdf-file", COMMITTED_URDF, "--knot", "unknot"], "--knot"),
        (["info", "--knot", "figure_eight", "--c", "40"], "--c"),
    ],
)
def test_knot_options_that_cannot_apply_are_errors(argv, named, capsys):
    """Knot options that a URDF file or a catalogue knot overrides are refused by name."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"no {named} with it" in err


def test_urdf_file_takes_active_set_and_cut(capsys):
    """--active and --cut apply to a loaded URDF file."""
    argv = ["info", "--urdf-file", COMMITTED_URDF, "--active", "ABCDEG", "--cut", "A"]
    assert main(argv) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "active='ABCDEG'" in first
    assert "cut='A'" in first


def test_workspace_takes_limits_per_joint(capsys):
    """--joint-limit LABEL=LOW:HIGH limits one joint; a bad label is refused."""
    argv = ["workspace", "--samples", "12", "--no-progress", "--joint-limit", "D=-0.05:0.05"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "joint limits none, except D=-0.05:0.05" in out
    assert "joint limit" in out.split("rejected:")[1].splitlines()[0]  # D's range is tight
    assert main(["workspace", "--samples", "4", "--joint-limit", "Q=1:2"]) == 2
    assert "LABEL=LOW:HIGH" in capsys.readouterr().err

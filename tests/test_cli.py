"""The lkm command line, run in-process through main(argv)."""

from __future__ import annotations

import numpy as np

import lkm_pin
from lkm_pin.cli import main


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


def test_bad_input_exits_2_with_the_reason(capsys):
    """Lengths that do not close give exit status 2 and the closure condition."""
    assert main(["rates", "1", "1", "1", "1", "1", "1", "--c", "60"]) == 2
    assert "a + c = 2 b" in capsys.readouterr().err


def test_wrong_number_of_rates_exits_2(capsys):
    """Five rates for six active joints is reported, not crashed on."""
    assert main(["rates", "1", "2", "3", "4", "5"]) == 2
    assert "6 finite rates" in capsys.readouterr().err

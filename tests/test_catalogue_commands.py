"""Every knot that `lkm knots` lists works with every command that builds a manipulator.

"Works" is the command line's contract: status 0, or a documented refusal (2 for
an actuation with no invertible J_p, 3 for a track that stops) in one line that
says why; `lkm info` and `lkm singular` always succeed.
"""

from __future__ import annotations

import pytest

from lkm_pin.cli import main
from lkm_pin.knots import catalog

NAMES = catalog.names()


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str], str]:
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.err.strip().splitlines(), captured.out


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("command", ["info", "singular"])
def test_info_and_singular_show_every_catalogue_knot(name, command, capsys):
    status, errors, out = _run([command, "--knot", name], capsys)
    assert status == 0 and errors == [], errors
    line = next(x for x in out.splitlines() if x.startswith("admissible active sets"))
    assert " of the " in line and " candidates " in line


@pytest.mark.parametrize("name", NAMES)
def test_every_command_runs_or_refuses_in_one_line(name, capsys, tmp_path):
    n = catalog.get(name).n
    rates = ["0.01"] * (n - 6)
    commands = [
        ["rates", *rates],
        ["urdf", "-o", str(tmp_path / "knot.urdf")],
        ["solve", *rates],
        ["modes", *rates],
        ["track", "--rows", "5", "-o", str(tmp_path / "rows.csv")],
        ["workspace", "--samples", "8", "--no-progress"],
    ]
    for argv in commands:
        status, errors, _ = _run([*argv, "--knot", name], capsys)
        assert status in (0, 2, 3), (argv, status, errors)
        assert len(errors) <= (0 if status == 0 else 1) + (argv[0] == "track"), (argv, errors)
        assert "Traceback" not in "\n".join(errors)

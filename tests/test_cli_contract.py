"""The command line's contract: every bad argument is one line on stderr and exit 2.

Every subcommand is driven with garbage: unknown options, words where numbers
belong, out-of-range counts, sizes, ports, seeds, ranges and radii, unknown
joints and knots, missing or unreadable files, unwritable outputs. Each must
end with the documented usage status (2) and exactly one line on stderr, with
no traceback. The matrix runs in-process (``main(argv)``); a few cases run as
real processes to check what a terminal sees, and ``--debug`` / ``LKM_DEBUG``
bring the traceback back.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lkm_pin.cli import main
from lkm_pin.cli.commands import build_parser
from lkm_pin.cli.contract import EXIT_USAGE

#: Garbage per option; every subcommand that has the option is driven with each value.
GARBAGE = {
    "--rows": ["x", "-5", "0", "1"],
    "--samples": ["x", "-1", "0"],
    "--workers": ["x", "-3", "0", "999"],
    "--port": ["x", "70000", "0", "-1"],
    "--width": ["x", "0", "-5", "99999"],
    "--height": ["x", "0"],
    "--fps": ["x", "-1", "0", "nan", "inf"],
    "--seed": ["x", "-1", "1.5"],
    "--range": ["x", "-1", "0", "nan", "1e9"],
    "--link-radius": ["x", "-1", "0", "nan", "1e9"],
    "--a": ["x", "-1", "0", "nan", "7"],
    "--b": ["-1"],
    "--c": ["nan"],
    "--cut": ["Z", "99", ""],
    "--active": ["QQ", "ABC", "AAAAAA", ""],
    "--knot": ["nope", ""],
    "--urdf-file": ["/nonexistent", "/etc/passwd", "/dev/null", "/tmp"],
    "--limit": ["x", "nan", "-1", "0"],
    "--joint-limit": ["Q=1:2", "A=x:y", "A"],
    "--to": ["x", "1", "1e300"],
    "--path": ["/nonexistent", "/etc/passwd", "/dev/null", "/tmp"],
    "--format": ["xml"],
    "--q": ["x", "1", "nan"],
    "--guess": ["x", "1", "nan"],
    "--branch": ["x", "", "home"],
    "--twist": ["x", "1", "nan"],
    "--host": ["256.1.1.1", "nope.invalid"],
    "-o": ["/nonexistent/x", "/tmp"],
    "--plot": ["/nonexistent/x.png", "x.txt", "/tmp"],
}


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _positionals(name: str, tmp: Path) -> list[str]:
    """Valid positional arguments of a subcommand, so that the garbage is what fails."""
    vertices = tmp / "vertices.csv"
    if not vertices.exists():
        vertices.write_text("x,y,z\n0,0,0\n1,0,0\n1,1,0\n0,1,0\n")
    return {
        "rates": ["0.1"] * 6,
        "solve": ["0.1"] * 6,
        "snapshot": [str(tmp / "out.png")],
        "identify": [str(vertices)],
    }.get(name, [])


def _cases(tmp: Path) -> list[list[str]]:
    cases = []
    for name, sub in _subcommands().items():
        flags = {flag for action in sub._actions for flag in action.option_strings}
        positional = _positionals(name, tmp)
        cases.append([name, "--no-such-option"])
        cases.append([name, *positional, "stray", "words"])
        if positional:
            cases.append([name])  # a required positional missing
        for flag, values in GARBAGE.items():
            if flag in flags:
                cases += [[name, *positional, flag, value] for value in values]
        if name in ("rates", "solve"):
            cases += [[name, "x"], [name, *["nan"] * 6], [name, *["0.1"] * 5]]
    return cases


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    status = main(argv)
    return status, capsys.readouterr().err.strip().splitlines()


def test_the_matrix_covers_every_subcommand(tmp_path):
    """No subcommand escapes the garbage matrix, and each gets several cases."""
    names = [case[0] for case in _cases(tmp_path)]
    for name in _subcommands():
        assert names.count(name) >= 2, name


def test_every_subcommand_rejects_garbage_in_one_line_with_status_2(tmp_path, capsys):
    """Unknown options, bad numbers, bad joints, knots and files: one line, exit 2."""
    failures = []
    for argv in _cases(tmp_path):
        status, lines = _run(argv, capsys)
        if status != EXIT_USAGE or len(lines) != 1 or "Traceback" in "\n".join(lines):
            failures.append((argv, status, lines[:3]))
    assert not failures, failures[:5]
    assert not list(tmp_path.glob("out.png*")), "a refused snapshot wrote a file"


def test_usage_errors_name_the_command_and_point_at_its_help(capsys):
    status, lines = _run(["workspace", "--samples", "many"], capsys)
    assert status == EXIT_USAGE
    assert lines == [
        "lkm workspace: error: argument --samples: invalid int value: 'many' "
        "(see lkm workspace --help)"
    ]


def test_bad_values_name_the_value_and_what_would_be_valid(capsys):
    status, lines = _run(["workspace", "--workers", "999"], capsys)
    assert status == EXIT_USAGE
    assert lines[0].startswith("lkm workspace: error: invalid --workers: got 999; expected at most")


def _lkm(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "lkm_pin.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )


def test_a_real_process_prints_one_line_and_no_traceback():
    done = _lkm("solve", "0.1", "0.1", "0.1", "0.1", "0.1", "0.1", "--active", "ABQ")
    assert done.returncode == EXIT_USAGE
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("lkm solve: error: invalid active: got 'ABQ'")


@pytest.mark.parametrize("switch", ["flag", "env"])
def test_debug_brings_the_traceback_back(switch):
    env = dict(os.environ)
    args = ["solve", *["0.1"] * 6, "--active", "ABQ"]
    if switch == "flag":
        args.append("--debug")
    else:
        env["LKM_DEBUG"] = "1"
    done = _lkm(*args, env=env)
    assert done.returncode == EXIT_USAGE
    assert "Traceback (most recent call last)" in done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("lkm solve: error: invalid active")


def test_an_internal_error_is_one_line_with_status_1(monkeypatch, capsys):
    """A defect (an exception that is not the package's own) is reported, not dumped."""
    from lkm_pin.cli import commands

    def broken(args: argparse.Namespace) -> int:
        raise ZeroDivisionError("division by zero")

    parser = commands.build_parser

    def patched() -> argparse.ArgumentParser:
        built = parser()
        built._subparsers._group_actions[0].choices["knots"].set_defaults(func=broken)  # type: ignore[union-attr]
        return built

    monkeypatch.setattr(commands, "build_parser", patched)
    status, lines = _run(["knots"], capsys)
    assert status == 1
    assert lines == [
        "lkm knots: internal error: ZeroDivisionError: division by zero "
        "(run with --debug for the traceback)"
    ]

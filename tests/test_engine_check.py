"""lkm-engine-check: the engine's C++ algorithms alone agree with the package's Python results."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

import lkm_pin
from lkm_pin.engine import _engine

#: The program and the package solve the same Newton iteration from the same
#: start on the same model, each to |e| <= 1e-10; they agree far within this [rad].
AGREEMENT = 1e-9

#: Active angles [rad]: the program's default (2 modes) and a set with 4 modes.
CASES = {
    "default": ("A,B,C,J,K,L", (0.1, -0.2, 0.15, 0.05, -0.1, 0.2)),
    "four modes": ("A,B,C,J,K,L", (0.35, 0.3, -0.3, 0.2, 0.25, -0.35)),
}

URDF = Path(__file__).resolve().parents[1] / "urdf" / "trefoil_lkm.urdf"


def program() -> Path:
    """The installed lkm-engine-check, next to the compiled module."""
    path = Path(_engine.__file__).with_name("lkm-engine-check")
    assert path.is_file(), f"the package build installs {path}"
    return path


def run(active: str, angles: tuple[float, ...]) -> dict[str, list[list[float]]]:
    """The program's records by tag."""
    out = subprocess.run(
        [str(program()), str(URDF), "--active", active, "--at", ",".join(map(repr, angles))],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    records: dict[str, list[list[float]]] = {}
    for line in out.stdout.splitlines():
        tag, *values = line.split()
        records.setdefault(tag, []).append([float(v) for v in values])
    return records


@pytest.fixture(scope="module")
def robot() -> lkm_pin.KnotManipulator:
    return lkm_pin.KnotManipulator.from_urdf(URDF.read_text())


def test_the_program_links_no_python():
    """The program's shared libraries include no libpython and no boost.python."""
    libraries = subprocess.run(
        ["ldd", str(program())], capture_output=True, text=True, check=True
    ).stdout
    assert "libpinocchio" in libraries
    assert "libpython" not in libraries and "boost_python" not in libraries


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_solve_agrees_with_the_package(robot, case):
    """The program's closure from home is the package's Newton solve from home."""
    active, angles = CASES[case]
    records = run(active, angles)
    assert records["joints"] == [[12.0]]
    status, iterations, error = records["solve"][0]
    assert status == 0 and iterations >= 1 and error <= 1e-10
    q = np.array(records["q"][0])
    expected = robot.solve_closure(np.array(angles), branch="any")
    assert robot.closure_error_norm(q) <= 1e-9
    np.testing.assert_allclose(q, expected, rtol=0.0, atol=AGREEMENT)


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_modes_agree_with_the_package(robot, case):
    """The program's assembly modes are the package's, mode for mode."""
    active, angles = CASES[case]
    records = run(active, angles)
    count, complete, complex_count = records["modes"][0]
    expected = robot.assembly_modes(np.array(angles))
    assert expected.complete and complete == 1.0
    assert complex_count == expected.complex_count
    found = np.array(records.get("mode", []))
    assert int(count) == len(expected.modes) == len(found) >= 2
    for mode in expected.modes:
        gaps = np.abs(np.angle(np.exp(1j * (found - mode.q)))).max(axis=1)
        assert gaps.min() <= AGREEMENT, f"mode {mode.q} not among the program's"


ENGINE = Path(__file__).resolve().parents[1] / "lkm_pin" / "engine"


@pytest.mark.parametrize("folder", ["include/lkm", "src"])
def test_the_algorithms_include_no_python(folder):
    """No header or source of the algorithms includes Python, boost.python or eigenpy."""
    files = sorted((ENGINE / folder).glob("*.[hc]pp"))
    assert files
    for path in files:
        includes = [line for line in path.read_text().splitlines() if line.startswith("#include")]
        for line in includes:
            assert not any(name in line for name in ("Python.h", "boost/python", "eigenpy")), (
                f"{path.name}: {line}"
            )


def test_every_header_is_guarded():
    """Each header starts its code with #pragma once."""
    for path in sorted((ENGINE / "include" / "lkm").glob("*.hpp")):
        code = [
            line for line in path.read_text().splitlines() if line and not line.startswith("//")
        ]
        assert code[0] == "#pragma once", path.name

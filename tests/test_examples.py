"""The example scripts and the README's example run as a user would run them."""

from __future__ import annotations

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


#: Arguments that make the serving examples stop by themselves.
EXAMPLE_ARGS = {"view_trefoil.py": ["--seconds", "1"], "animate_trefoil.py": ["--seconds", "1"]}


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script):
    """Each example exits 0 as `python examples/NAME.py` (serving ones with --seconds 1)."""
    args = [sys.executable, str(script), *EXAMPLE_ARGS.get(script.name, [])]
    result = subprocess.run(
        args, capture_output=True, text=True, timeout=300, cwd=ROOT, check=False
    )
    assert result.returncode == 0, result.stderr


def _readme_blocks() -> list[tuple[str, str]]:
    """(section heading, code) of each python block in the README, in order."""
    text = (ROOT / "README.md").read_text()
    blocks = []
    for match in re.finditer(r"```python\n(.*?)```", text, flags=re.S):
        headings = re.findall(r"^#+ (.+)$", text[: match.start()], flags=re.M)
        blocks.append((headings[-1] if headings else "top", match.group(1)))
    return blocks


README_BLOCKS = _readme_blocks()


def test_readme_has_python_examples():
    """The README has python blocks for the example test to run."""
    assert README_BLOCKS, "README has no python example"


@pytest.mark.parametrize(
    "code", [pytest.param(code, id=heading) for heading, code in README_BLOCKS]
)
def test_readme_python_example_runs(code, tmp_path, monkeypatch):
    """Each python block of the README runs, and the assertions in it hold."""
    monkeypatch.chdir(tmp_path)
    runpy.run_path(_write(tmp_path / "readme_example.py", code))


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


def test_dynamics_example_reports_a_conserved_energy():
    """examples/dynamics.py runs the 0.3 s free fall to its end with the energy kept."""
    result = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "dynamics.py")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    fall = re.search(r"0\.3 s of free fall in 300 RK4 steps .* drift (\S+) J", result.stdout)
    assert fall is not None, result.stdout
    assert abs(float(fall.group(1))) < 1e-6
    assert "free fall stopped at t = " in result.stdout  # with the interference check
    assert "written to a temporary file" in result.stdout

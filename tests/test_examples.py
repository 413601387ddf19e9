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


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's Python block runs and its printed claims hold."""
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        runpy.run_path(_write(tmp_path / "readme_example.py", block))


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)

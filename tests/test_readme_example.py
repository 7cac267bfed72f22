"""The README's Python example is examples/drag_maze.py, and it runs as written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def readme_python_block() -> str:
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)
    assert blocks, "README.md has no python example"
    return blocks[0]


def test_readme_example_is_the_examples_file() -> None:
    assert readme_python_block() == (ROOT / "examples" / "drag_maze.py").read_text()


@pytest.mark.slow
def test_readme_example_runs_as_written(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "drag_maze.py")], cwd=tmp_path,
                         capture_output=True, text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "success coverage:" in out.stdout
    data = np.load(tmp_path / "logs" / "example" / "evaluations.npz")
    assert list(data["timesteps"]) == [1500, 3000]
    assert (tmp_path / "logs" / "example" / "representation.pt").exists()

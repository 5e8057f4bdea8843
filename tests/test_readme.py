"""The README's library example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks(section: str) -> list[str]:
    text = (ROOT / "README.md").read_text()
    body = text.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", body, re.S)


def test_the_library_example_runs(rail_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("MCCB_RAIL_DIR", str(rail_dir))
    monkeypatch.chdir(tmp_path)  # it saves skill.npz into the working directory
    (block,) = _python_blocks("Using the library")
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    X, D = scope["X"], scope["D"]
    assert X.shape == (100, 3) and D.shape == (6, 100, 3)
    assert np.min(X[:, 2]) >= -1e-7
    assert np.max(np.linalg.norm(np.diff(X, axis=0), axis=1)) <= 0.02 + 1e-7
    assert (tmp_path / "skill.npz").is_file()


def test_the_simulator_example_runs(rail_dir, tmp_path, monkeypatch):
    monkeypatch.setenv("MCCB_RAIL_DIR", str(rail_dir))
    monkeypatch.chdir(tmp_path)
    (library,) = _python_blocks("Using the library")
    (simulator,) = _python_blocks("The simulator")
    scope: dict = {}
    exec(compile(library, "README.md", "exec"), scope)
    exec(compile(simulator, "README.md", "exec"), scope)
    assert scope["result"].success
    assert (tmp_path / "out.mp4").stat().st_size > 10_000

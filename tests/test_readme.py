"""The README's library example runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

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


def _splicer():
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_splice", ROOT / "scripts" / "readme_splice.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_scripts_share_one_splicer_and_it_keeps_the_readme_intact():
    splice = _splicer().splice
    text = (ROOT / "README.md").read_text()
    keys = re.findall(r"<!-- ([a-z]+:[a-z]+):begin -->", text)
    assert {"results:loo", "results:train", "sim:run", "sim:embedded", "sim:rail"} <= set(keys)
    for key in keys:  # splicing each block's own text back gives the README byte for byte
        begin, end = f"<!-- {key}:begin -->", f"<!-- {key}:end -->"
        block = text.split(begin, 1)[1].split(end, 1)[0]
        assert splice(text, key, block) == text
    changed = splice(text, "sim:run", "new text")
    assert "<!-- sim:run:begin -->\nnew text\n<!-- sim:run:end -->" in changed
    assert changed.replace("new text", text.split("<!-- sim:run:begin -->\n", 1)[1].split(
        "\n<!-- sim:run:end -->", 1)[0]) == text
    with pytest.raises(SystemExit, match="no-such:key"):
        splice(text, "no-such:key", "x")
    for script in ("make_results.py", "make_sim_results.py"):
        source = (ROOT / "scripts" / script).read_text()
        assert "from readme_splice import update" in source and "def splice" not in source

"""The README runs as written: every shell and Python block after the Quick start, in order, in a fresh folder.

How the README is run (the rules a README edit has to keep):

* **The folder.** A fresh temporary folder ``work/repo`` plays the repository root, with
  ``work/shared/data/rail`` beside it (a link to the RAIL recordings, as on the
  development machine), and ``MCCB_RAIL_DIR`` set as the brief's environment sets it.
  Where the recordings are absent (a user's machine), the blocks that read them
  (:func:`_needs_rail`) are left out, every other block still runs, and the test then
  skips naming the blocks it could not run.
  Nothing of the repository is copied: a block that needs a repository file must say so
  here. Every block runs with that folder as its working directory, in README order, so a
  block may use what an earlier one wrote (as a reader following the README does).
* **The programs.** ``.venv/bin/python`` and ``.venv/bin/mccb`` in that folder are small
  scripts that run this test's interpreter (``sys.executable``) and the ``mccb`` entry
  point installed beside it, so every line runs exactly as printed.
* **The Quick start's block** (its install-and-run lines) is not run here (CI runs them).
  What it leaves behind for later blocks, ``runs/picking/`` of ``mccb run picking``, is
  made first by the same command with ``--scenes 1 --video none``.
* **Small arguments.** A block preceded by ``<!-- readme-test: "A" -> "B"; 'C' -> 'D' -->``
  runs with each ``A`` replaced by ``B`` (each ``A`` must occur in the block, so the marker
  cannot go stale); nothing else is changed. The README uses it for fewer scenes, skills,
  methods and datasets, and fewer video frames (``--fps 5``): the same code paths, less of them.
* **Shell blocks** (``bash``/``sh``) run with ``bash -euo pipefail``: every command must
  exit 0. **Python blocks** run each in a fresh interpreter, so each must define what it
  uses; a few get a check of what they promise appended (:data:`PYTHON_CHECKS`). A Python
  block that defines a ``def test_...`` function is a pytest file (a lab's CI): it is saved
  as ``test_readme_block_N.py`` and run by ``python -m pytest``, every test passing.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FENCE = re.compile(r"(?:<!-- readme-test: (?P<rules>.*?) -->\s*\n)?```(?P<lang>[a-z]*)\n(?P<body>.*?)```", re.S)
RULE = re.compile(r'"([^"]+)"\s*->\s*"([^"]*)"|\'([^\']+)\'\s*->\s*\'([^\']*)\'')
RUNNABLE = ("bash", "sh", "python")
#: A Python block that is a pytest file (run by pytest, not as a script).
PYTEST_FILE = re.compile(r"^def test_", re.M)
#: Checks appended to the Python block containing the key: what the README says it gives.
PYTHON_CHECKS = {
    "sim.track(": "assert result.success, result.report['checks']\n"
                  "import os; assert os.path.getsize('picking.mp4') > 10_000\n",
    "sim.plan_scenes(": "assert len(verdicts) == 3 and all(v is True for v in verdicts.values()), verdicts\n",
    "ClosedLoop(": "assert closed.success and not open_loop.success, (open_loop.report['checks'], closed.report['checks'])\n"
                   "assert len(closed.replans) == 1 and np.array_equal(closed.rollout.times, open_loop.rollout.times)\n",
    "mccb.preprocess(": "assert D.shape == (6, 100, 3) and X.shape == (100, 3)\n"
                        "assert X[:, 2].min() >= -1e-7\n"
                        "assert np.linalg.norm(np.diff(X, axis=0), axis=1).max() <= 0.02 + 1e-7\n"
                        "assert mccb.MCCB.load('skill.npz').n_nodes_ == 100\n",
}


def _blocks(text: str) -> list[dict]:
    """Every fenced block: language, body, substitution rules, and the ``## `` section it is in."""
    out = []
    for m in FENCE.finditer(text):
        heads = re.findall(r"^## (.+)$", text[:m.start()], re.M)
        rules = [(a or c, b or d) for a, b, c, d in RULE.findall(m.group("rules") or "")]
        if m.group("rules") is not None and not rules:
            raise AssertionError(f"unreadable readme-test marker: {m.group('rules')!r}")
        out.append({"lang": m.group("lang"), "body": m.group("body"), "rules": rules,
                    "section": heads[-1] if heads else ""})
    return out


def _runnable() -> list[dict]:
    """The shell and Python blocks after the Quick start's own (its install-and-run lines)."""
    blocks = [b for b in _blocks(README.read_text()) if b["lang"] in RUNNABLE]
    first = next(i for i, b in enumerate(blocks) if b["section"] == "Quick start")
    assert "pip install" in blocks[first]["body"], "the Quick start's first block installs mccb"
    return blocks[first + 1:]


def _commands(body: str) -> list[str]:
    """The command lines of a shell block (comments dropped, continuations joined)."""
    return [line.strip() for line in body.replace("\\\n", " ").splitlines()
            if line.strip() and not line.strip().startswith("#")]


def test_the_readme_has_its_blocks_and_every_command_runs_from_the_venv():
    blocks = _runnable()
    shell = [c for b in blocks if b["lang"] != "python" for c in _commands(b["body"])]
    assert ".venv/bin/mccb --version" in shell
    for needle in ("mccb sim scene", "mccb reproduce runs/picking/skill.npz --targets scene.json --out traj.npy",
                   "mccb sim track traj.npy", "mccb evaluate", "mccb run", "mccb benchmark sim", "mccb compare"):
        assert any(needle in c for c in shell), needle
    for c in shell:  # one convention everywhere: the venv's programs, from the repository root
        for part in re.split(r"&&|\|\||;|\|", c):
            word = shlex.split(part)[0] if part.strip() else ".venv/bin/"
            assert word.startswith(".venv/bin/"), f"{c!r}: run {word} as .venv/bin/{word}"
    text = README.read_text()
    # Prose may name a command (`mccb run SKILL`), but an inline Python or pip line is one to run. Sections
    # between <!-- KEY:begin --> and <!-- KEY:end --> are written by scripts and other issues: not linted here.
    after = text.split("## Quick start", 1)[1].split("\n## ", 1)[1]
    after = re.sub(r"<!-- ([a-z:]+):begin.*?<!-- \1:end -->", "", after, flags=re.S)
    bare = [s for s in re.findall(r"`([^`\n]+)`", after) if re.match(r"(python3?|pip) ", s)]
    assert not bare, f"inline commands without .venv/bin/: {bare}"
    for b in blocks:
        for old, _ in b["rules"]:
            assert old in b["body"], f"readme-test marker {old!r} is not in its block"


def test_the_readme_cites_the_paper_and_says_where_the_data_comes_from():
    text = README.read_text()
    (bib,) = [b["body"] for b in _blocks(text) if b["lang"] == "bibtex"]
    assert "@inproceedings{" in bib
    assert "title     = {Skill Acquisition via Automated Multi-Coordinate Cost Balancing}" in bib
    assert "Ravichandar, Harish and Ahmadzadeh, S. Reza and Rana, M. Asif and Chernova, Sonia" in bib
    assert "ICRA" in bib and "2019" in bib
    data = text.split("## The data", 1)[1].split("\n## ", 1)[0]
    for needle in ("kinesthetic", "real robot", "../shared/data/rail", "MCCB_RAIL_DIR", "subject_5_picking.mat"):
        assert needle in data, needle


#: What a block that reads the paper's RAIL recordings says.
RAIL_BLOCK = re.compile(r"\.\./shared/data/rail|rail_path\(|load_rail\(|--source rail|"
                        r"evaluate (all|picking|pressing|pushing)\b")


def _needs_rail(body: str) -> bool:
    return RAIL_BLOCK.search(body) is not None


@pytest.fixture
def rail_or_none() -> Path | None:
    """The RAIL folder when the recordings are here, else None (see the module doc)."""
    from conftest import RAIL_SKILLS, _rail_folder

    folder = _rail_folder()
    return folder if all((folder / f"subject_5_{s}.mat").is_file() for s in RAIL_SKILLS) else None


def _workspace(tmp_path: Path, rail_dir: Path | None) -> tuple[Path, dict]:
    repo = tmp_path / "repo"
    bin_ = repo / ".venv" / "bin"
    bin_.mkdir(parents=True)
    entry = Path(sys.executable).parent / "mccb"
    assert entry.is_file(), f"the mccb entry point is not installed beside {sys.executable}"
    for name, target in (("python", sys.executable), ("mccb", str(entry))):
        script = bin_ / name
        script.write_text(f"#!/bin/sh\nexec {shlex.quote(target)} \"$@\"\n")
        script.chmod(0o755)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONUNBUFFERED": "1"}
    if rail_dir is not None:
        (tmp_path / "shared" / "data").mkdir(parents=True)
        (tmp_path / "shared" / "data" / "rail").symlink_to(rail_dir.resolve(), target_is_directory=True)
        env["MCCB_RAIL_DIR"] = str(rail_dir.resolve())
    else:
        env.pop("MCCB_RAIL_DIR", None)
    return repo, env


def _run(cmd: list[str], cwd: Path, env: dict, what: str) -> None:
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (f"{what} exited {proc.returncode}\n--- stdout\n{proc.stdout[-3000:]}\n"
                                  f"--- stderr\n{proc.stderr[-3000:]}")


@pytest.mark.slow
def test_every_block_after_the_quick_start_runs_as_printed(tmp_path, rail_or_none):
    repo, env = _workspace(tmp_path, rail_or_none)
    # what the Quick start leaves: runs/picking/ of `mccb run picking` (here with one scene)
    _run([".venv/bin/mccb", "run", "picking", "--scenes", "1", "--video", "none"], repo, env,
         "the Quick start's mccb run picking")
    blocks = _runnable()
    assert len(blocks) >= 6
    left_out = []
    for i, block in enumerate(blocks):
        body = block["body"]
        for old, new in block["rules"]:
            body = body.replace(old, new)
        where = f"README block {i} ({block['lang']}, section {block['section']!r}):\n{body}"
        if rail_or_none is None and _needs_rail(body):
            left_out.append(f"{i} ({block['section']})")
            continue
        if block["lang"] == "python" and PYTEST_FILE.search(body):
            script = repo / f"test_readme_block_{i}.py"
            script.write_text(body)
            _run([".venv/bin/python", "-m", "pytest", "-q", "-p", "no:cacheprovider", script.name], repo, env, where)
        elif block["lang"] == "python":
            checks = "".join(c for key, c in PYTHON_CHECKS.items() if key in body)
            script = repo / f".readme_block_{i}.py"
            script.write_text(body + "\n" + checks)
            _run([".venv/bin/python", script.name], repo, env, where)
        else:
            _run(["bash", "-euo", "pipefail", "-c", body], repo, env, where)
    # what the blocks promise, beyond their exit codes
    import json

    import numpy as np

    assert json.loads((repo / "traj.json").read_text())["success"]
    targets, X = json.loads((repo / "scene.json").read_text()), np.load(repo / "traj.npy")
    assert np.allclose(X[0], targets["start"], atol=1e-9, rtol=0)
    assert np.allclose(X[-1], targets["goal"], atol=1e-9, rtol=0)
    for v in targets["via"]:
        assert np.allclose(X[v["node"]], v["point"], atol=1e-9, rtol=0)
    assert (repo / "traj.mp4").stat().st_size > 10_000
    import xml.etree.ElementTree as ET

    cases = ET.parse(repo / "picking.xml").getroot().findall("./testsuite/testcase")  # --junit picking.xml
    assert [c.get("name") for c in cases] == ["scene_00"] and cases[0].get("classname") == "picking.mccb[embedded]"
    if left_out:
        from conftest import RAIL_HINT

        pytest.skip(f"every other block ran; blocks {', '.join(left_out)} read the RAIL recordings: {RAIL_HINT}")


def _splicer():
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_splice", ROOT / "scripts" / "readme_splice.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_scripts_share_one_splicer_and_it_keeps_the_readme_intact():
    splice = _splicer().splice
    text = README.read_text()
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

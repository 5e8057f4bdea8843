"""The commands write what the declared baseline writes, byte for byte apart from wall times.

``tests/output_changes.md`` logs every deliberate change of outputs; the last commit that edits it is
the baseline (:func:`compare_outputs.baseline_revision`). This test runs ``mccb run`` (two scenes,
one filmed), ``mccb sim scene``, ``mccb reproduce`` and ``mccb sim track`` (filmed) once with the
baseline's code and once with this tree's, on the same seeds, and compares every file they wrote:
reports, tables, figures, videos, models and traces. A restructuring or a speed-up that keeps every
bit passes it; a change of outputs must say so in ``tests/output_changes.md``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import compare_outputs  # noqa: E402 - the script is the implementation this test runs

pytestmark = pytest.mark.slow


def _history() -> str | None:
    """Why the baseline cannot be found here (a copy without git history), or None."""
    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--is-shallow-repository"], capture_output=True,
                         text=True, check=False)
    if out.returncode != 0:
        return "not a git checkout"
    return "a shallow clone (git fetch --unshallow)" if out.stdout.strip() == "true" else None


def test_the_comparison_sees_a_changed_file(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        (d / "run").mkdir(parents=True)
        (d / "run" / "report.json").write_text('{"x": 1, "timings_s": {"total": 1.0}}')
        (d / "run" / "report.md").write_text("Wall time 3.0 s.\n")
    (b / "run" / "report.md").write_text("Wall time 9.5 s.\n")
    (b / "run" / "report.json").write_text('{"x": 1, "timings_s": {"total": 2.0}}')
    assert compare_outputs.compare_folders(a, b) == []  # wall times only
    (b / "run" / "report.json").write_text('{"x": 2, "timings_s": {"total": 2.0}}')
    (b / "run" / "extra.npz").write_bytes(b"")
    assert compare_outputs.compare_folders(a, b) == ["only in b: run/extra.npz", "differs: run/report.json"]


def test_every_command_writes_what_the_baseline_writes(tmp_path):
    why = _history()
    assert why is None, f"the output baseline is a git commit; this copy is {why}"
    rev = compare_outputs.baseline_revision()
    base_tree = compare_outputs.export_tree(rev, tmp_path / "tree")
    compare_outputs.run_commands(base_tree, tmp_path / "base")
    compare_outputs.run_commands(ROOT, tmp_path / "this")
    written = list((tmp_path / "this").rglob("*.mp4"))
    assert len(written) == 2 and (tmp_path / "this" / "run" / "report.html").is_file()
    assert compare_outputs.compare_folders(tmp_path / "base", tmp_path / "this", (base_tree, ROOT)) == [], \
        f"outputs differ from the baseline {rev[:12]}; if on purpose, say so in tests/output_changes.md"

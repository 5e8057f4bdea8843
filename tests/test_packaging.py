"""The wheel ships every package and the MJCF assets; the core never imports MuJoCo."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = set()
    for top in ("mccb", "sim"):
        for init in (ROOT / top).rglob("__init__.py"):
            if "__pycache__" not in init.parts:
                found.add(".".join(init.parent.relative_to(ROOT).parts))
    assert found - listed == set(), f"add these packages to pyproject.toml: {sorted(found - listed)}"
    assert config["package-dir"]["sim.assets"] == "assets"
    assert list((ROOT / "assets").glob("*.xml")), "no MJCF in assets/"


def test_importing_the_core_does_not_import_mujoco():
    code = "import sys, mccb, mccb.model, mccb.metrics, mccb.datasets; " \
           "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control', 'mink')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"

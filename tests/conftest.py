"""Shared pytest fixtures for the mccb test suite."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
RAIL_SKILLS = ("picking", "pressing", "pushing")


@pytest.fixture(scope="session")
def rail_dir() -> Path:
    """Folder holding the RAIL ``subject_5_<skill>.mat`` files.

    Taken from the environment variable ``MCCB_RAIL_DIR``, else
    ``../shared/data/rail`` beside the project root.  Tests that use it are
    skipped when the files are absent (CI makes sure they are present).
    """
    env = os.environ.get("MCCB_RAIL_DIR", "").strip()
    folder = Path(env).expanduser() if env else PROJECT_ROOT.parent / "shared" / "data" / "rail"
    missing = [s for s in RAIL_SKILLS if not (folder / f"subject_5_{s}.mat").is_file()]
    if missing:
        pytest.skip(
            f"RAIL data not found in {folder} (missing subject_5_{{{','.join(missing)}}}.mat); "
            "set MCCB_RAIL_DIR=/path/to/folder/with/subject_5_<skill>.mat to run these tests."
        )
    return folder


@pytest.fixture(scope="session")
def picking_demos(rail_dir: Path):
    """RAIL picking, preprocessed as in the paper: (6, 100, 3)."""
    import mccb

    return mccb.preprocess(mccb.datasets.load_rail(rail_dir / "subject_5_picking.mat"), n_nodes=100)


@pytest.fixture(scope="session")
def picking_model(picking_demos):
    """MCCB fitted on RAIL picking with the paper's via nodes 31 and 64."""
    import mccb

    return mccb.MCCB(weights="auto", random_state=0).fit(picking_demos, via_nodes=[31, 64])


@pytest.fixture(scope="session")
def synthetic_demos():
    """Six smooth, varied 3-D demonstrations (60 nodes) with no external data."""
    import numpy as np

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 60)
    demos = []
    for _ in range(6):
        a, b, c = rng.normal(1.0, 0.1, 3)
        demos.append(np.c_[t + 0.02 * a, a * np.sin(np.pi * t), 0.3 * b * np.sin(2 * np.pi * t) + 0.05 * c])
    return np.stack(demos)

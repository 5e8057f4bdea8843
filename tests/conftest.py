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
    """The paper's MCCB (weights="paper") fitted on RAIL picking with its via nodes 31 and 64."""
    import mccb

    return mccb.MCCB(weights="paper", random_state=0).fit(picking_demos, via_nodes=[31, 64])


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


# --- sim fixtures (tests/test_sim_*.py) -------------------------------------------------


@pytest.fixture(scope="session")
def sim_rail_dir() -> Path:
    """The RAIL data folder for the simulator's tests (``MCCB_RAIL_DIR`` or ../shared).

    The data is always present beside the project and in CI, so a missing file is a
    failure, not a skip.
    """
    env = os.environ.get("MCCB_RAIL_DIR", "").strip()
    folder = Path(env).expanduser() if env else PROJECT_ROOT.parent / "shared" / "data" / "rail"
    missing = [s for s in RAIL_SKILLS if not (folder / f"subject_5_{s}.mat").is_file()]
    if missing:
        pytest.fail(f"RAIL data missing in {folder}: subject_5_{{{','.join(missing)}}}.mat (set MCCB_RAIL_DIR)")
    return folder


@pytest.fixture(scope="session")
def sim_rail_demos(sim_rail_dir: Path):
    """``{skill: (demos (6, 100, 3), durations (6,))}``: RAIL preprocessed to 100 nodes by mccb."""
    import numpy as np

    import mccb

    out = {}
    for skill in RAIL_SKILLS:
        pos, times = mccb.datasets.load_rail(sim_rail_dir / f"subject_5_{skill}.mat", return_time=True)
        demos = np.asarray(mccb.preprocess(pos, n_nodes=100))
        out[skill] = (demos, np.array([float(t[-1] - t[0]) for t in times]))
    return out

"""Shared pytest fixtures for the mccb test suite."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
RAIL_SKILLS = ("picking", "pressing", "pushing")


#: What to do when the paper's recordings are absent, for the skip message.
RAIL_HINT = ("the paper's RAIL recordings (subject_5_{picking,pressing,pushing}.mat) are not here: set "
             "MCCB_RAIL_DIR=/path/to/the/folder holding them, or place them in ../shared/data/rail beside the "
             "project")


def _rail_folder() -> Path:
    env = os.environ.get("MCCB_RAIL_DIR", "").strip()
    return Path(env).expanduser() if env else PROJECT_ROOT.parent / "shared" / "data" / "rail"


@pytest.fixture(scope="session")
def rail_dir() -> Path:
    """Folder holding the RAIL ``subject_5_<skill>.mat`` files (``MCCB_RAIL_DIR``, else ``../shared/data/rail``).

    Only the tests that need the paper's own recordings (to compare with its tables, or to map
    them into the simulator) take it; they skip, saying what to set, where the files are absent
    (a user's machine), and fail in CI (``MCCB_STRICT_TESTS=1``, see :func:`pytest_runtest_makereport`).
    """
    folder = _rail_folder()
    missing = [s for s in RAIL_SKILLS if not (folder / f"subject_5_{s}.mat").is_file()]
    if missing:
        pytest.skip(f"needs {RAIL_HINT} (looked in {folder})")
    return folder


#: The embedded demonstrations of the simulator's picking skill (RAIL format, 6 demonstrations, via
#: nodes 31 and 64 as the paper's picking): realistic 3-D input for every test that needs no recording.
EMBEDDED_PICKING = PROJECT_ROOT / "sim" / "data" / "picking_demos.mat"


@pytest.fixture(scope="session")
def picking_demos():
    """Picking demonstrations preprocessed as in the paper: (6, 100, 3), from the package's own data."""
    import mccb

    return mccb.preprocess(mccb.datasets.load_rail(EMBEDDED_PICKING), n_nodes=100)


@pytest.fixture(scope="session")
def rail_picking_demos(rail_dir: Path):
    """The paper's RAIL picking recordings, preprocessed as in the paper: (6, 100, 3)."""
    import mccb

    return mccb.preprocess(mccb.datasets.load_rail(rail_dir / "subject_5_picking.mat"), n_nodes=100)


@pytest.fixture(scope="session")
def picking_model(picking_demos):
    """The paper's MCCB (weights="paper") fitted on the picking demonstrations with via nodes 31 and 64."""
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


@pytest.fixture
def tmpfs(tmp_path):
    """``tmpfs(size)``: a fresh file system of ``size`` (e.g. ``"16k"``) mounted in ``tmp_path``, the way a
    nearly full disk behaves; unmounted after the test."""
    import subprocess

    mounted = []

    def mount(size: str) -> Path:
        mnt = tmp_path / f"tmpfs{len(mounted)}"
        mnt.mkdir()
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], check=True)
        mounted.append(mnt)
        return mnt

    yield mount
    for mnt in reversed(mounted):
        subprocess.run(["umount", str(mnt)], check=True)


@pytest.fixture(scope="session")
def sim_rail_dir(rail_dir: Path) -> Path:
    """The RAIL data folder for the simulator's tests (the same as :func:`rail_dir`)."""
    return rail_dir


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


# --- strict runs: nothing may skip ---------------------------------------------------------

#: Set to 1 (``.ci/run`` does) and a test that would skip fails instead, with its reason: in CI every
#: test must run (the RAIL recordings, chromium and the rest are there).
STRICT_ENV = "MCCB_STRICT_TESTS"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and os.environ.get(STRICT_ENV, "").strip() not in ("", "0") and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"{STRICT_ENV} is set, so nothing may skip; this test skipped: {reason}"

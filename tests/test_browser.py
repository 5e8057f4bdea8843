"""report.html in a real headless browser (Debian's chromium + chromium-driver, driven by selenium).

The page loads with no console error, every file it links exists, its video element has
metadata (a duration matching the video's frames) and the screenshot is not blank.
CI installs the browser (.ci/run); a machine without it skips these tests, saying what to install
(and fails them in CI, where ``MCCB_STRICT_TESTS=1`` turns every skip into a failure).
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from mccb.cli import main

pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture(autouse=True, scope="module")
def _needs_a_browser():
    """Skip before any run is made when there is no browser to open its page in."""
    if CHROMIUM is None or CHROMEDRIVER is None:
        pytest.skip("needs a headless browser: apt-get install -y chromium chromium-driver (Debian's; .ci/run "
                    "installs them)")


def _driver(width: int = 1280, height: int = 1100):
    chromium, chromedriver = CHROMIUM, CHROMEDRIVER
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = chromium
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={width},{height}", "--hide-scrollbars", "--mute-audio"):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(chromedriver), options=opts)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "picking"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", "picking", "--scenes", "1", "--out", str(out)]) == 0
    return out


def _load(run_folder: Path, page: str = "report.html") -> dict:
    driver = _driver()
    try:
        driver.get((run_folder / page).as_uri())
        deadline = time.monotonic() + 30
        state = None
        while time.monotonic() < deadline:
            state = driver.execute_script(
                "const v = document.querySelector('video');"
                "return v ? {ready: v.readyState, duration: v.duration, error: v.error && v.error.code} : null;")
            if state is None or state["ready"] >= 1 or state["error"]:
                break
            time.sleep(0.2)
        links = driver.execute_script(
            "return [...document.querySelectorAll('[href],[src]')]"
            ".map(e => e.getAttribute('href') || e.getAttribute('src'));")
        images = driver.execute_script(
            "return [...document.querySelectorAll('img')].filter(i => i.loading !== 'lazy')"
            ".map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0]);")
        logs = driver.get_log("browser")
        png = driver.get_screenshot_as_png()
    finally:
        driver.quit()
    return {"video": state, "links": links, "images": images, "logs": logs, "png": png}


def test_report_in_a_headless_browser(run_folder, tmp_path):
    """One page load (the run behind it is the slow part, so one test, run on one worker)."""
    import imageio.v3 as iio

    page = _load(run_folder)

    # no console error
    errors = [e for e in page["logs"] if e.get("level") in ("SEVERE", "ERROR")]
    assert errors == [], errors

    # every linked file exists; the figures load
    links = [u for u in page["links"] if not u.startswith("data:")]
    assert "scene_00.mp4" in links and "scene_00.json" in links
    for u in links:
        assert (run_folder / u).is_file(), f"{u} is linked but missing"
    assert page["images"] and all(ok for _, ok in page["images"]), page["images"]

    # the video element has the video's duration
    state = page["video"]
    assert state is not None and state["error"] is None, state
    assert state["ready"] >= 1
    frames = json.loads((run_folder / "report.json").read_text())["scenes"][0]["report"]["video_frames"]
    assert state["duration"] == pytest.approx(frames / 30, abs=0.1)

    # the screenshot is not blank, and the verdict banner leads it
    shot = tmp_path / "report.png"
    shot.write_bytes(page["png"])
    img = iio.imread(shot)[..., :3].astype(int)
    assert img.shape[0] > 500 and img.shape[1] > 800
    assert img.std() > 20
    assert len(np.unique(img.reshape(-1, 3) // 16, axis=0)) > 50  # text, table, video, not a flat page
    green = (img[..., 1] > img[..., 0] + 60) & (img[..., 1] > img[..., 2] + 40)
    red = (img[..., 0] > img[..., 1] + 80) & (img[..., 0] > img[..., 2] + 80)
    assert max(green[:300].sum(), red[:300].sum()) > 5000, "the verdict banner should lead the page"


@pytest.fixture(scope="module")
def stress_folder(tmp_path_factory) -> Path:
    """A one-rollout sweep whose open-loop method fails, so its failure is filmed (exit 1: it failed
    the nominal level of its one axis)."""
    out = tmp_path_factory.mktemp("browser") / "stress"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["stress", "pushing", "--axes", "mid_move", "--levels", "mid_move=0.05", "--scenes", "1",
                     "--methods", "mccb-paper", "--workers", "1", "--out", str(out)]) == 1
    return out


def test_the_stress_page_in_a_headless_browser(stress_folder):
    page = _load(stress_folder, "stress.html")
    errors = [e for e in page["logs"] if e.get("level") in ("SEVERE", "ERROR")]
    assert errors == [], errors
    links = [u for u in page["links"] if not u.startswith("data:") and not u.startswith("#")]
    video = "axes/mid_move/0.05/mccb-paper/scene_00.mp4"
    assert video in links and "fig_mid_move.png" in links
    for u in links:
        assert (stress_folder / u).is_file(), f"{u} is linked but missing"
    assert page["images"] and all(ok for _, ok in page["images"]), page["images"]
    state = page["video"]  # the first failure's video plays, for as long as it was filmed
    assert state is not None and state["error"] is None and state["ready"] >= 1, state
    frames = json.loads((stress_folder / video.replace(".mp4", ".json")).read_text())["report"]["video_frames"]
    assert state["duration"] == pytest.approx(frames / 30, abs=0.1)

"""The README's report screenshot and video frame (docs/report/report.png, docs/report/video_frame.png).

Runs ``mccb run picking`` on the RAIL recordings (4 scenes), opens its
report.html in Debian's headless chromium (selenium) and saves a screenshot, then saves
the last frame of the first scene's video (caption, legend and verdict). A PNG over
200 kB is palette-quantised.

    python scripts/make_report_figures.py [--scenes 4] [--out runs/report_demo] [--docs docs/report]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Largest PNG committed under docs/ (bytes); larger ones are palette-quantised.
MAX_BYTES = 200_000


def screenshot(html: Path, png: Path, width: int = 1200, height: int = 1000) -> Path:
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = shutil.which("chromium") or "chromium"
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={width},{height}", "--hide-scrollbars", "--mute-audio"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver") or "chromedriver"), options=opts)
    try:
        driver.get(html.resolve().as_uri())
        for _ in range(100):  # wait for the video's first frame
            if driver.execute_script("const v = document.querySelector('video'); return !v || v.readyState >= 2;"):
                break
            time.sleep(0.1)
        raw = driver.get_screenshot_as_png()
    finally:
        driver.quit()
    png.write_bytes(raw)
    if png.stat().st_size > MAX_BYTES:
        _quantise(png, png)
    return png


def _quantise(src: Path, dst: Path, colors: int = 256) -> None:
    """A palette PNG (a fraction of the RGB PNG's size); octree keeps small saturated areas' colours."""
    from PIL import Image

    Image.open(src).convert("RGB").quantize(colors=colors, method=Image.Quantize.FASTOCTREE).save(dst, optimize=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--out", default=str(ROOT / "runs" / "report_demo"))
    ap.add_argument("--docs", default=str(ROOT / "docs" / "report"))
    ap.add_argument("--rail-dir", default=os.environ.get("MCCB_RAIL_DIR", str(ROOT.parent / "shared" / "data" / "rail")))
    args = ap.parse_args(argv)
    from mccb.cli import main as sim_main

    out, docs = Path(args.out), Path(args.docs)
    docs.mkdir(parents=True, exist_ok=True)
    code = sim_main(["run", "picking", "--demos", str(Path(args.rail_dir) / "subject_5_picking.mat"),
                     "--scenes", str(args.scenes), "--out", str(out), "--force"])
    if code not in (0, 1):  # 1: a scene failed its verdict (the report shows it; not an error here)
        return code
    shot = screenshot(out / "report.html", docs / "report.png")
    import imageio.v3 as iio

    frames = iio.imread(out / "scene_00.mp4", index=None)
    iio.imwrite(docs / "video_frame.png", frames[-1])  # the held verdict frame: caption, legend, verdict
    if (docs / "video_frame.png").stat().st_size > MAX_BYTES:
        _quantise(docs / "video_frame.png", docs / "video_frame.png")
    for p in (shot, docs / "video_frame.png"):
        print(f"{p} ({p.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Videos: decodable MP4 with the right frame count, motion, cameras and via overlays."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

import sim
from sim.exceptions import UnknownCameraError
from sim.report.video import FAIL_RGB, PASS_RGB, VERDICT_HOLD_S, Annotator, VideoRenderer
from sim.scene.scene import Scene
from sim.skills import PickingLayout


@pytest.fixture(scope="module")
def sim_picking_video(tmp_path_factory):
    layout = PickingLayout()
    X, via = layout.scripted_path(40)
    path = tmp_path_factory.mktemp("video") / "picking.mp4"
    result = sim.track(X, layout=layout, via_nodes=via, duration=5.0, video=sim.Video(path, 1, 4, "mccb"),
                       settings=sim.RolloutSettings(camera="top"))
    return path, result


HOLD = round(VERDICT_HOLD_S * 30)
#: Caption band, verdict banner and legend of a 640x480 video (the regions text is drawn in).
GEOM = Annotator(640, 480, "", with_via=True)


def _scene_pixels(frame: np.ndarray) -> np.ndarray:
    """The frame without the caption band, the verdict banner and the legend's rows."""
    return frame[2 * GEOM.band_h:GEOM.legend_box[1]]


def test_video_decodes_with_one_frame_per_thirtieth_of_a_second(sim_picking_video):
    path, result = sim_picking_video
    frames = iio.imread(path, index=None)
    t_end = float(result.rollout.times[-1])
    expected = int(np.floor(t_end * 30 + 1e-9)) + 1 + HOLD  # + the held verdict frames
    assert frames.shape == (expected, 480, 640, 3)
    assert result.report["video_frames"] == expected
    assert result.report["video"] == str(path)


def test_video_shows_motion(sim_picking_video):
    path, _ = sim_picking_video
    frames = iio.imread(path, index=None).astype(float)
    step = np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3))
    assert (step > 0.05).sum() > len(step) // 3, "most frames should differ from the previous one"
    assert np.abs(frames[-1] - frames[0]).mean() > 1.0


def _count(frame: np.ndarray, channel: int) -> int:
    """Pixels where ``channel`` (0 red, 1 green) dominates the other two by 60 levels."""
    c = frame.astype(int)
    others = [c[..., i] for i in range(3) if i != channel]
    return int(((c[..., channel] > others[0] + 60) & (c[..., channel] > others[1] + 60)).sum())


def test_via_spheres_turn_green_when_hit(sim_picking_video):
    path, result = sim_picking_video
    assert all(v["hit"] for v in result.report["via_points"])
    frames = iio.imread(path, index=None)
    first, last = _scene_pixels(frames[0]), _scene_pixels(frames[-1])
    assert _count(first, 0) > 40 and _count(first, 1) < 5   # red spheres, nothing green
    assert _count(last, 1) > 40 and _count(last, 0) < 10    # both green


def test_cameras_give_different_views_and_unknown_camera_is_refused():
    scene = Scene(PickingLayout())
    views = {}
    for cam in ("front", "side"):
        with VideoRenderer(scene, None, camera=cam) as video:
            views[cam] = video.capture().astype(float)
        assert views[cam].shape == (480, 640, 3) and views[cam].std() > 10
    assert np.abs(views["front"] - views["side"]).mean() > 10
    with pytest.raises(UnknownCameraError, match="front, side, top"):
        VideoRenderer(scene, None, camera="ceiling")
    with pytest.raises(ValueError, match="unknown camera"):
        X, via = PickingLayout().scripted_path(20)
        sim.track(X, layout=PickingLayout(), via_nodes=via, video="never.mp4",
                  settings=sim.RolloutSettings(camera="ceiling"))


def test_caption_names_the_scene_and_time_and_the_end_holds_the_verdict(sim_picking_video):
    path, result = sim_picking_video
    assert result.success
    frames = iio.imread(path, index=None).astype(int)
    band = slice(0, GEOM.band_h)
    # the caption band is darkened text on every frame, and its clock moves
    assert frames[0, band].mean() < frames[0, 2 * GEOM.band_h:].mean()
    assert np.abs(frames[0, band] - frames[45, band]).mean() > 0.3
    # the held frames are identical and carry a green "PASSED" banner; the rollout's frames have none
    held = frames[-HOLD:]
    assert np.abs(held - held[0]).mean() < 1.0  # the same frame, up to the codec's noise
    banner = held[0, GEOM.band_h + 3:2 * GEOM.band_h - 3]
    assert np.abs(np.median(banner.reshape(-1, 3), axis=0) - PASS_RGB).max() < 30
    assert np.abs(np.median(frames[-HOLD - 1, GEOM.band_h + 3:2 * GEOM.band_h - 3].reshape(-1, 3), axis=0)
                  - PASS_RGB).max() > 30


def test_failed_rollout_ends_on_a_red_banner_naming_the_failed_check(tmp_path):
    from sim.skills import PressingLayout

    layout = PressingLayout()
    X, via = layout.scripted_path(30)
    X = X.copy()
    X[:, 2] += 0.08  # never low enough to press a peg
    path = tmp_path / "failed.mp4"
    result = sim.track(X, layout=layout, via_nodes=via, duration=4.0, video=path,
                       settings=sim.RolloutSettings(fps=10, width=320, height=240))
    assert not result.success
    from sim.verdict.checks import verdict_line

    assert verdict_line(result.report).startswith("FAILED - ")
    last = iio.imread(path, index=None)[-1].astype(int)
    geom = Annotator(320, 240, "", with_via=True)
    banner = last[geom.band_h + 2:2 * geom.band_h - 2]
    reds = (banner[..., 0] > banner[..., 1] + 80).mean()
    assert reds > 0.5, "the verdict banner should be red"


def test_each_skill_has_a_default_camera_and_a_video_without_camera_uses_it(tmp_path):
    from sim.scene import CAMERAS
    from sim.skills import SKILLS, PressingLayout, layout_class

    cams = {s: layout_class(s).default_camera for s in SKILLS}
    assert set(cams.values()) <= set(CAMERAS)
    assert cams["pressing"] == "side"  # the pegs in view, not behind the arm
    layout = PressingLayout()
    X, via = layout.scripted_path(20)
    first = {}
    for cam in (None, "side", "front"):
        path = tmp_path / f"{cam}.mp4"
        sim.track(X, layout=layout, via_nodes=via, duration=1.0, video=path,
                  settings=sim.RolloutSettings(camera=cam, fps=2, width=160, height=120))
        first[cam] = iio.imread(path, index=None)[0].astype(int)
    assert np.abs(first[None] - first["side"]).mean() < 1.0
    assert np.abs(first[None] - first["front"]).mean() > 10

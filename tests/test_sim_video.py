"""Videos: decodable MP4 with the right frame count, motion, cameras and via overlays."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

import sim
from sim.exceptions import UnknownCameraError
from sim.render import VideoRenderer
from sim.scene import Scene
from sim.skills import PickingLayout


@pytest.fixture(scope="module")
def sim_picking_video(tmp_path_factory):
    layout = PickingLayout()
    X, via = layout.scripted_path(40)
    path = tmp_path_factory.mktemp("video") / "picking.mp4"
    result = sim.track(X, layout=layout, via_nodes=via, duration=2.0, video=path, camera="top")
    return path, result


def test_video_decodes_with_one_frame_per_thirtieth_of_a_second(sim_picking_video):
    path, result = sim_picking_video
    frames = iio.imread(path, index=None)
    t_end = float(result.rollout.times[-1])
    expected = int(np.floor(t_end * 30 + 1e-9)) + 1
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
    first, last = frames[0], frames[-1]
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
        sim.track(X, layout=PickingLayout(), via_nodes=via, video="never.mp4", camera="ceiling")

"""Scenes on every core: same results for any worker count, reused trackers, executor errors."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from mccb.cli import main
from mccb.exceptions import InvalidInputError
from mccb.parallel import ExecutorUnavailableError, LocalExecutor, make_executor, run_ordered
from mccb.parallel import ExecutorSpec
from sim.api import Simulator, track
from sim.control.tracker import Tracker
from sim.jobs.config import RunConfig
from sim.jobs.demonstrations import load_demonstrations
from sim.jobs.run import learn_skill, reproduce_in_scene, run_skill
from sim.jobs.worker import SceneTask, track_scene
from sim.scene.scene import Scene
from sim.skills.variations import random_layouts


def _fails_on_two(x: int) -> int:
    if x == 2:
        raise InvalidInputError("task 2 is bad")
    return -x


def test_local_pool_returns_results_in_task_order_and_raises_the_tasks_error():
    seen = []
    with LocalExecutor(2) as ex:
        assert ex.map(abs, [-5, 3, -1, 0, -7], on_done=lambda i, r: seen.append((i, r))) == [5, 3, 1, 0, 7]
        assert ex.map(abs, [-2]) == [2]  # the same executor serves a second map
        with pytest.raises(InvalidInputError, match="task 2 is bad"):
            ex.map(_fails_on_two, [0, 1, 2, 3])
    assert sorted(seen) == [(0, 5), (1, 3), (2, 1), (3, 0), (4, 7)]
    assert run_ordered(abs, [-1, -2, -3], workers=2) == [1, 2, 3]


def test_bad_executor_requests_are_refused_before_anything_runs():
    with pytest.raises(InvalidInputError, match="choose from local, ray"):
        make_executor("spark")
    with pytest.raises(InvalidInputError, match="only for the ray executor"):
        make_executor("local", address="auto")
    with pytest.raises(InvalidInputError, match="workers must be at least 1"):
        make_executor("local", workers=0)


def test_a_missing_ray_names_the_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    with pytest.raises(ExecutorUnavailableError, match=r'pip install "mccb\[ray\]"'):
        make_executor("ray")


def test_cli_refuses_bad_workers_and_executors_with_exit_code_2(tmp_path, capsys, monkeypatch):
    out = tmp_path / "r"
    assert main(["run", "picking", "--scenes", "2", "--video", "none", "--workers", "0", "--out", str(out)]) == 2
    assert "--workers: expected an integer of at least 1, got '0'" in capsys.readouterr().err
    assert main(["run", "picking", "--scenes", "2", "--executor", "spark", "--out", str(out)]) == 2
    assert "invalid choice: 'spark'" in capsys.readouterr().err
    assert main(["run", "picking", "--scenes", "2", "--address", "auto", "--out", str(out)]) == 2
    assert "only for the ray executor" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)
    assert main(["benchmark", "sim", "--executor", "ray", "--scenes", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert 'pip install "mccb[ray]"' in err and len(err.strip().splitlines()) == 1
    assert not out.exists()  # nothing written for a refused run


def _without_timings(path):
    report = json.loads((path / "report.json").read_text())
    report.pop("timings_s")
    return report


def test_run_report_is_identical_for_one_and_two_workers(tmp_path):
    for workers in (1, 2):
        run_skill(RunConfig("pressing", n_scenes=4, seed=7, out=tmp_path / f"w{workers}", video="none",
                            executor=ExecutorSpec(workers=workers)))
    assert _without_timings(tmp_path / "w1") == _without_timings(tmp_path / "w2")
    assert (tmp_path / "w1" / "report.json").read_text().split('"timings_s"')[0] == \
        (tmp_path / "w2" / "report.json").read_text().split('"timings_s"')[0]


def test_a_reused_tracker_gives_the_same_rollout_as_a_new_one():
    data = load_demonstrations("picking")
    model = learn_skill(data)
    first, second = random_layouts(data.layout, 2, seed=4)
    X2, _ = reproduce_in_scene(model, second, data.via_nodes)
    fresh = track(X2, layout=second, via_nodes=data.via_nodes, duration=data.duration).report
    simulator = Simulator()
    X1, _ = reproduce_in_scene(model, first, data.via_nodes)
    simulator.track(X1, layout=first, via_nodes=data.via_nodes, duration=data.duration)  # another scene first
    reused = simulator.track(X2, layout=second, via_nodes=data.via_nodes, duration=data.duration)
    assert reused.report == fresh
    (tracker,) = simulator._trackers.values()  # one robot, one tracker: reused, and driving the new scene
    assert reused.scene is tracker.scene and simulator.scenes.n_reposed == 1
    outcome = track_scene(SceneTask(X=X2, layout=second, via_nodes=tuple(data.via_nodes), duration=data.duration))
    assert outcome.report == fresh and outcome.video_bytes is None


def test_a_tracker_refuses_a_scene_with_another_timestep():
    tracker = Tracker(Scene(None))
    with pytest.raises(ValueError, match="timestep"):
        tracker.reset(Scene(None, timestep=0.001))


def test_filmed_scene_in_a_pool_writes_the_same_video_and_report_as_in_process(tmp_path):
    reports = {}
    for workers in (1, 2):  # 1 first: the test process renders, so the pool must not fork its GL context
        out = tmp_path / f"w{workers}"
        run_skill(RunConfig("pushing", n_scenes=2, seed=1, out=out, video="first", executor=ExecutorSpec(workers=workers)))
        reports[workers] = _without_timings(out)
        assert reports[workers]["videos"] == ["scene_00.mp4"]
        assert reports[workers]["scenes"][0]["report"]["video"] == str(out / "scene_00.mp4")
    assert (tmp_path / "w1" / "scene_00.mp4").read_bytes() == (tmp_path / "w2" / "scene_00.mp4").read_bytes()
    for s1, s2 in zip(reports[1]["scenes"], reports[2]["scenes"]):
        s1["report"].pop("video"), s2["report"].pop("video")
        assert s1 == s2


def test_incremental_path_overlay_draws_the_same_frames_as_a_full_redraw(monkeypatch):
    import sim.report.video as render
    from sim.report.video import VideoRenderer
    from sim.control.trajectory import TimedTrajectory

    monkeypatch.setattr(render, "MAX_PATH_SEGMENTS", 6)  # reach the thinning of a long path
    scene = Scene()
    X = np.stack([np.linspace(0.35, 0.6, 40), np.linspace(-0.1, 0.15, 40), np.full(40, 0.3)], 1)
    traj = TimedTrajectory(X, duration=1.2)
    incremental = VideoRenderer(scene, None, width=160, height=120)
    full = VideoRenderer(scene, None, width=160, height=120)
    for v in (incremental, full):
        v.set_paths(planned=X, via_targets=X[[10, 25]], via_windows=[(0.0, 0.6), (0.5, 1.0)], tolerance=0.02)
    frames = []

    def on_tick(k, t, rollout):
        before = len(incremental._achieved)
        incremental.on_tick(k, t, rollout)
        full._overlay_base = None  # forget what the slots hold: write every overlay geom again
        full.on_tick(k, t, rollout)
        if len(incremental._achieved) > before:  # a frame was drawn
            frames.append((incremental.renderer.render().copy(), full.renderer.render().copy(),
                           incremental.renderer.scene.ngeom, full.renderer.scene.ngeom))

    Tracker(scene).rollout(traj, on_tick=on_tick)
    incremental.close(), full.close()
    assert incremental._path_stride > 1  # the path was thinned at least once
    assert any(full._via_hit)  # a via sphere turned green on the way
    assert len(frames) > 30
    for a, b, na, nb in frames:
        assert na == nb
        np.testing.assert_array_equal(a, b)

"""The Ray executor on a local Ray instance of 2 CPUs: the same results as the local pool, byte for byte."""

from __future__ import annotations

import json
from functools import partial

import pytest
import ray  # in the test extra: pip install -e ".[test]"

from mccb.exceptions import InvalidInputError
from mccb.parallel import RayExecutor
from mccb.validation import check_positive_int
from mccb.parallel import ExecutorSpec
from sim.jobs.benchmark import benchmark
from sim.jobs.config import BenchmarkConfig, RunConfig
from sim.jobs.run import run_skill

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ray_executor():
    if ray.is_initialized():
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    executor = RayExecutor()  # joins the instance started above
    yield executor
    ray.shutdown()


def test_ray_runs_tasks_in_order_and_raises_the_tasks_own_error(ray_executor):
    seen = []
    assert ray_executor.map(abs, [-3, 1, -2], on_done=lambda i, r: seen.append(i)) == [3, 1, 2]
    assert sorted(seen) == [0, 1, 2]
    assert ray_executor.workers == 2
    # Tasks must be importable on the cluster (mccb's own functions are): a partial of one.
    with pytest.raises(InvalidInputError, match="scenes must be at least 1, got 0"):
        ray_executor.map(partial(check_positive_int, name="scenes"), [3, 1, 0, 2])


def test_mccb_run_on_ray_writes_the_same_report_and_video_as_the_local_pool(tmp_path, ray_executor):
    texts = {}
    for name, executor in (("local", None), ("ray", ray_executor)):
        out = tmp_path / name
        config = RunConfig("picking", n_scenes=3, seed=2, out=out, video="first", executor=ExecutorSpec(workers=1))
        run_skill(config, executor=executor)
        texts[name] = (out / "report.json").read_text().split('"timings_s"')[0].replace(str(out), "OUT")
    assert texts["local"] == texts["ray"]
    assert json.loads((tmp_path / "ray" / "report.json").read_text())["videos"] == ["scene_00.mp4"]
    assert (tmp_path / "local" / "scene_00.mp4").read_bytes() == (tmp_path / "ray" / "scene_00.mp4").read_bytes()


def test_benchmark_on_ray_gives_the_local_pools_rows(ray_executor):
    config = BenchmarkConfig(skills=["pressing"], methods=["mccb", "dmp"], n_scenes=2, seed=3,
                             executor=ExecutorSpec(workers=2))
    assert benchmark(config, executor=ray_executor) == benchmark(config)


def test_a_stress_sweep_on_ray_gives_the_local_pools_results(tmp_path, ray_executor):
    from sim.jobs.stress import StressConfig, run_stress

    summaries = {}
    for name, executor in (("local", None), ("ray", ray_executor)):
        config = StressConfig("pushing", axes=("mid_move",), levels={"mid_move": (0.05,)}, n_scenes=1,
                              methods=("mccb-paper-online", "mccb-paper"), video="none", out=tmp_path / name,
                              executor=ExecutorSpec(workers=1))
        summary = run_stress(config, executor=executor).summary
        summaries[name] = {k: v for k, v in summary.items() if k not in ("run", "replan_ms")}  # the machine's
    assert summaries["local"] == summaries["ray"]
    assert summaries["ray"]["axes"]["mid_move"]["methods"]["mccb-paper-online"]["success"] == [1.0]
    for f in sorted((tmp_path / "local").rglob("scene_*.json")):
        assert f.read_bytes() == (tmp_path / "ray" / f.relative_to(tmp_path / "local")).read_bytes(), f

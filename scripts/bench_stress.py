"""Benchmark of ``mccb stress``: the mid-motion goal, the default sweep's wall time, the IK reference's share.

Prints, with the load average before and after each part (``os.getloadavg``; the machine is shared):

* ``--goal``: on every skill, 20 scenes whose moving prop (picking's second block, pressing's peg
  base, pushing's box) moves 5 cm at a random time of the first half of the motion: the success of
  ``mccb-online`` (target: at least 95 %) and of the open-loop ``mccb`` (target: visibly lower), and
  the re-plans' median, p99 and max wall time (target: under 1 ms and 2 ms);
* ``--sweep SKILL``: the default sweep of one skill (``mccb stress SKILL``: every axis, its default
  levels, 10 scenes, the default methods, the first failures filmed) on ``--workers`` (default 2)
  processes: wall time (target: at most 10 minutes on 2 cores), rollouts, and how many reused their
  path's IK reference;
* ``--ik``: one picking rollout's parts, timed in this process: the IK reference (``Tracker.plan``),
  the physics with it given, and the scene's re-posing -- what reusing the reference saves a rollout.

Usage: ``python scripts/bench_stress.py [--goal] [--sweep SKILL] [--ik] [--workers N] [--out DIR]``
(no part named: all three, the sweep on picking). Exits 1 if a target is missed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from mccb.parallel import ExecutorSpec

SKILLS = ("picking", "pressing", "pushing")


def _load() -> str:
    return f"{os.getloadavg()[0]:.2f}"


def goal(out: Path, workers: int) -> bool:
    from sim.jobs.stress import StressConfig, run_stress

    ok = True
    print("mid-motion move of 5 cm, 20 scenes per skill (mccb-online: re-planning; mccb: open loop)")
    for skill in SKILLS:
        load = _load()
        t0 = time.perf_counter()
        config = StressConfig(skill, axes=("mid_move",), levels={"mid_move": (0.05,)}, n_scenes=20,
                              methods=("mccb-online", "mccb"), video="none", out=out / f"goal-{skill}",
                              executor=ExecutorSpec(workers=workers))
        s = run_stress(config).summary
        m = s["axes"]["mid_move"]["methods"]
        online, open_loop = m["mccb-online"], m["mccb"]
        r = s["replan_ms"]
        print(f"  {skill:<9} mccb-online {online['passed'][0]:>2}/20 (95% CI {online['ci95'][0]}), "
              f"mccb {open_loop['passed'][0]:>2}/20 (most failed: {open_loop['most_failed'][0]}); "
              f"re-plans {r['n']}: median {r['median']:.3f} ms, p99 {r['p99']:.3f} ms, max {r['max']:.3f} ms "
              f"(CPU time {r['cpu_median']:.3f}, {r['cpu_p99']:.3f}, {r['cpu_max']:.3f} ms); "
              f"{time.perf_counter() - t0:.0f} s, load {load} -> {_load()}")
        ok &= online["success"][0] >= 0.95 and open_loop["success"][0] < online["success"][0] - 0.3
        ok &= r["median"] < 1.0 and r["p99"] < 2.0
    return ok


def sweep(skill: str, out: Path, workers: int) -> bool:
    from sim.jobs.stress import StressConfig, run_stress

    load = _load()
    t0 = time.perf_counter()
    c0 = os.times()
    s = run_stress(StressConfig(skill, out=out / f"sweep-{skill}", executor=ExecutorSpec(workers=workers))).summary
    wall = time.perf_counter() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.children_user - c0.children_user)
    run = s["run"]
    print(f"default sweep of {skill} ({len(s['axes'])} axes x 5 levels x {s['n_scenes']} scenes x "
          f"{len(s['methods'])} methods): {run['rollouts']} rollouts in {wall:.0f} s on {workers} workers "
          f"(target <= 600 s; CPU {cpu:.0f} s of this process and its workers), "
          f"{run['ik_references_reused']} of them reused their path's IK reference; load {load} -> {_load()}")
    for name, axis in s["axes"].items():
        margins = ", ".join(f"{m} {axis['methods'][m]['margin']}" for m in s["methods"])
        print(f"  {name:<17} margins: {margins}")
    r = s["replan_ms"]
    print(f"  re-plans ({r['method']}): {r['n']}, median {r['median']} ms, p99 {r['p99']} ms, max {r['max']} ms")
    return wall <= 600.0


def ik_share() -> bool:
    import numpy as np

    from sim.api import Simulator
    from sim.control.trajectory import TimedTrajectory
    from sim.jobs.demonstrations import load_demonstrations
    from sim.jobs.planning import plan_scene
    from sim.scene.cache import SceneCache

    demos = load_demonstrations("picking")
    scenes = SceneCache()
    simulator = Simulator(scenes)
    plan_t, physics_t, repose_t = [], [], []
    for k in range(5):
        scene = plan_scene(demos, 0, k)
        X, _ = scene.layout.scripted_path(100)
        t0 = time.perf_counter()
        sim_scene = scenes.scene(scene.layout)
        t1 = time.perf_counter()
        tracker = simulator._tracker(sim_scene, simulator_settings())
        timed = TimedTrajectory(scene.layout.frame.to_base(np.asarray(X)), demos.duration)
        plan = tracker.plan(timed)
        t2 = time.perf_counter()
        tracker.rollout(timed, plan=plan)
        t3 = time.perf_counter()
        repose_t.append(t1 - t0)
        plan_t.append(t2 - t1)
        physics_t.append(t3 - t2)
    med = statistics.median
    print(f"one picking rollout ({demos.duration:.1f} s, 5 scenes, medians): scene re-posed {med(repose_t) * 1e3:.0f} ms, "
          f"IK reference {med(plan_t) * 1e3:.0f} ms, physics and checks {med(physics_t) * 1e3:.0f} ms: reusing the "
          f"reference saves {med(plan_t) / (med(plan_t) + med(physics_t) + med(repose_t)):.0%} of a rollout; "
          f"load {_load()}")
    return True


def simulator_settings():
    from sim.api import RolloutSettings

    return RolloutSettings()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goal", action="store_true", help="the 5 cm mid-motion move on every skill")
    parser.add_argument("--sweep", metavar="SKILL", default=None, help="time the default sweep of SKILL")
    parser.add_argument("--ik", action="store_true", help="a rollout's parts")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default=None, help="where the sweeps write (default: a temporary folder)")
    args = parser.parse_args()
    everything = not (args.goal or args.sweep or args.ik)
    os.environ.setdefault("MUJOCO_GL", "egl")
    print(f"load average {_load()} at the start ({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory(prefix="bench-stress-") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        ok = True
        if args.ik or everything:
            ok &= ik_share()
        if args.goal or everything:
            ok &= goal(out, args.workers)
        if args.sweep or everything:
            ok &= sweep(args.sweep or "picking", out, args.workers)
    print("targets:", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Speed of the sim on every core and on Ray, against the serial code, measured in one session.

Prints:

1. A 40-scene ``mccb run picking --video none``: the serial code of an older commit
   (default ``665c3ca``, extracted with ``git archive``) against this code's pool at
   1 and 2 workers, and the ratio old / new; whether the reports agree (minus timings).
   Each round runs the old code and the 2-worker pool side by side, in turn first, and the
   ratio of each round is printed with their median (the machine's speed drifts between
   rounds more than within one).
2. A 200-scene ``mccb benchmark sim`` sweep (picking and pressing, five methods, 20
   scenes each) on the local pool and on a local Ray instance of the same CPUs, with
   Ray's start-up time, its overhead per task (no-op tasks, and the sweep's difference
   per task), and whether the two give the same rows.

Each measurement runs in a fresh Python process (imports excluded from the timing) and
prints ``os.getloadavg()`` before and after: the machine may be shared, so compare the
ratios, not the absolute times. Run from the repository root::

    MUJOCO_GL=egl nice python scripts/bench_parallel.py [--old 665c3ca] [--scenes 40] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

RUN = r"""
import json, sys, time
sys.path.insert(0, {path!r})
try:  # this tree: a run is described by its RunConfig
    from mccb.parallel import ExecutorSpec
    from sim.jobs.run import RunConfig, run_skill
    def job():
        return run_skill(RunConfig("picking", n_scenes={scenes}, seed=0, out={out!r}, video="none", force=True,
                                   executor=ExecutorSpec(workers={workers})))
except ImportError:  # an older tree (the serial reference): its keyword form
    from sim.pipeline import run_skill
    def job():
        return run_skill("picking", n_scenes={scenes}, seed=0, out={out!r}, video="none", force=True)
def main():
    t = time.perf_counter()
    r = job()
    print(json.dumps({{"wall": time.perf_counter() - t}}))
if __name__ == "__main__":
    main()
"""

SWEEP = r"""
import json, sys, time
sys.path.insert(0, {path!r})
from mccb.parallel import ExecutorSpec, RayExecutor
from sim.jobs.benchmark import BenchmarkConfig, benchmark
from sim.jobs.worker import make_sim_executor
def noop(x):
    return x
def main():
    t0 = time.perf_counter()
    ex = RayExecutor(num_cpus={workers}) if {ray!r} else make_sim_executor(ExecutorSpec("local", {workers}))
    started = time.perf_counter() - t0
    t = time.perf_counter()
    ex.map(noop, list(range(400)))
    noop_s = (time.perf_counter() - t) / 400
    t = time.perf_counter()
    config = BenchmarkConfig(skills=["picking", "pressing"], methods=["mccb", "uniform", "cartesian", "promp", "dmp"],
                             n_scenes={scenes}, seed=0)
    rows = benchmark(config, executor=ex)
    wall = time.perf_counter() - t
    ex.close()
    print(json.dumps({{"start": started, "noop": noop_s, "wall": wall, "rows": [list(map(str, r.__dict__.values())) for r in rows]}}))
if __name__ == "__main__":
    main()
"""


def load() -> str:
    return "load %.1f %.1f %.1f" % os.getloadavg()


def run_child(code: str) -> dict:
    """Run ``code`` in a new interpreter; its JSON line, the load average, and the CPU seconds it
    and its pool processes used (whole process, imports included; Ray's workers are not children)."""
    before = load()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"child failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["load"] = f"{before} -> {load()[5:]}"
    out["cpu"] = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return out


def _autogroup() -> bool:
    try:
        return Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1"
    except OSError:
        return False


def report_of(folder: Path) -> dict:
    rep = json.loads((folder / "report.json").read_text())
    rep.pop("timings_s")
    return rep


def extract(commit: str, into: Path) -> Path:
    archive = into / "old.tar"
    subprocess.run(["git", "archive", "-o", str(archive), commit], cwd=ROOT, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "old")
    return into / "old"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="665c3ca", help="commit of the serial reference (default 665c3ca)")
    ap.add_argument("--scenes", type=int, default=40, help="scenes of the mccb run (default 40)")
    ap.add_argument("--sweep-scenes", type=int, default=20, help="scenes per (skill, method) of the sweep "
                    "(default 20: 2 skills x 5 methods x 20 = 200)")
    ap.add_argument("--repeats", type=int, default=1, help="rounds of the run measurements (default 1)")
    ap.add_argument("--skip-sweep", action="store_true", help="only the mccb run comparison")
    args = ap.parse_args()
    print(f"cores {os.cpu_count()}, {load()} at start")
    with tempfile.TemporaryDirectory(prefix="bench-parallel-") as tmp:
        tmp = Path(tmp)
        old = extract(args.old, tmp)
        variants = {"old serial": (str(old), 1), "pool, 1 worker": (str(ROOT), 1), "pool, 2 workers": (str(ROOT), 2)}
        walls: dict[str, list[float]] = {k: [] for k in variants}
        cpus: dict[str, list[float]] = {k: [] for k in variants}
        print(f"\n1. mccb run picking --scenes {args.scenes} --video none (wall s, learn included, imports not)")
        for r in range(args.repeats):
            # interleaved, so drift in load hits all alike; the old code and the 2-worker pool run
            # next to each other, in turn first (ABBA), as their ratio is the target
            order = (["old serial", "pool, 2 workers"] if r % 2 == 0 else ["pool, 2 workers", "old serial"])
            for name in order + ["pool, 1 worker"]:
                path, workers = variants[name]
                out = tmp / name.replace(" ", "_").replace(",", "")
                res = run_child(RUN.format(path=path, scenes=args.scenes, out=str(out), workers=workers))
                walls[name].append(res["wall"])
                cpus[name].append(res["cpu"])
                print(f"   round {r + 1}  {name:<16} {res['wall']:7.1f} s   CPU {res['cpu']:6.1f} s   ({res['load']})")
        med = {k: statistics.median(v) for k, v in walls.items()}
        ref = med["old serial"]
        cpu = {k: statistics.median(v) for k, v in cpus.items()}
        for name in variants:
            print(f"   {name:<16} median {med[name]:7.1f} s   speed-up vs old serial {ref / med[name]:.2f}x   "
                  f"CPU {cpu[name]:6.1f} s ({cpu['old serial'] / cpu[name]:.2f}x less work), "
                  f"{cpu[name] / med[name]:.2f} cores busy")
        per_round = [a / b for a, b in zip(walls["old serial"], walls["pool, 2 workers"])]
        print(f"   per round, old serial / pool of 2 workers (measured side by side): "
              f"{', '.join(f'{x:.2f}x' for x in per_round)}; median {statistics.median(per_round):.2f}x "
              "(target >= 1.8x)")
        print("   (with sched_autogroup on, a busy machine gives this session a fixed CPU share, however many "
              "processes it runs: compare 'cores busy')" if _autogroup() else "")
        reps = {k: report_of(tmp / k.replace(" ", "_").replace(",", "")) for k in variants}
        print(f"   reports identical (minus timings): 1 vs 2 workers {reps['pool, 1 worker'] == reps['pool, 2 workers']}, "
              f"old vs pool {reps['old serial'] == reps['pool, 2 workers']}")
        if args.skip_sweep:
            return
        n = 2 * 5 * args.sweep_scenes
        print(f"\n2. benchmark sweep: picking, pressing x mccb, uniform, cartesian, promp, dmp x {args.sweep_scenes} "
              f"scenes = {n} scenes ({10 + n} tasks), 2 CPUs")
        res = {}
        for name, ray in (("local pool", False), ("local Ray", True)):
            res[name] = run_child(SWEEP.format(path=str(ROOT), workers=2, ray=ray, scenes=args.sweep_scenes))
            r = res[name]
            print(f"   {name:<10} sweep {r['wall']:7.1f} s   start-up {r['start']:5.2f} s   "
                  f"no-op task {r['noop'] * 1e3:6.2f} ms   ({r['load']})")
        d = (res["local Ray"]["wall"] - res["local pool"]["wall"]) / (10 + n)
        print(f"   Ray's overhead per task: {res['local Ray']['noop'] * 1e3:.2f} ms a no-op task "
              f"(pool {res['local pool']['noop'] * 1e3:.2f} ms); sweep difference {d * 1e3:+.1f} ms per task")
        print(f"   same rows on both: {res['local pool']['rows'] == res['local Ray']['rows']}")
    print(f"\n{load()} at end")


if __name__ == "__main__":
    main()

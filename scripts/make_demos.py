"""Record the embedded default demonstrations with the sim demonstrator.

Writes ``sim/data/<skill>_demos.mat`` (RAIL format, read by ``mccb.datasets.load_rail``)
for every registered skill (:func:`sim.skills.registry.names`; give ``--skills`` for some):
6 demonstrations each, seed 0. The main job
(``mccb run SKILL``) learns from these when no ``--demos`` file is given.

Usage: ``python scripts/make_demos.py [--seed 0] [--n-demos 6] [--out sim/data]``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sim.jobs.demonstrator import Demonstrator
from sim.skills import registry


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-demos", type=int, default=6)
    parser.add_argument("--skills", default=",".join(registry.names()),
                        help=f"comma-separated skills (default all: {', '.join(registry.names())})")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "sim" / "data")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    skills = [s.strip() for s in args.skills.split(",") if s.strip()]
    for skill in skills:
        registry.get(skill)  # an unknown name fails before anything is recorded
    for skill in skills:
        t0 = time.perf_counter()
        demos = Demonstrator(skill, seed=args.seed, n_demos=args.n_demos).demonstrate(progress=print)
        path = demos.save_mat(args.out / f"{skill}_demos.mat")
        print(f"{skill}: {len(demos.positions)} demonstrations, attempts {demos.attempts}, "
              f"{time.perf_counter() - t0:.1f} s -> {path}")


if __name__ == "__main__":
    main()

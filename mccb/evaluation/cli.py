"""``mccb evaluate DATASET --out DIR``: the paper's experiments (Sec. IV) and more.

Called by :mod:`mccb.cli` with the arguments after ``evaluate``. Returns the
exit code: 0 on success, 2 with a one-line message on stderr for bad input
(unknown dataset, missing RAIL data, an output folder that already holds
results, ...), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import difflib
import os
import sys
import time
from pathlib import Path
from typing import Sequence

from mccb.datasets import RAIL_DIR_ENV, RAIL_SKILLS
from mccb.evaluation.protocol import DATASET_CHOICES, DATASETS, METHODS, PROTOCOLS
from mccb.exceptions import InvalidInputError
from mccb.output import prepare_output_dir

__all__ = ["main", "build_parser", "RESULT_FILES", "existing_results"]

PROG = "mccb evaluate"
#: Files an evaluation writes besides the per-dataset figures.
RESULT_FILES = ("summary.csv", "per_demo.csv", "weights.csv", "summary.md")
#: Glob patterns of the figures.
FIGURE_PATTERNS = ("*_boxplots.png", "*_qualitative.png")


class _UsageError(Exception):
    """A bad command line: reported in one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mccb evaluate``."""
    p = _Parser(
        prog=PROG,
        description="Reproduce the experiments of Sec. IV of Ravichandar et al. (ICRA 2019) on the real data: "
        "the five MCCB weightings (and ProMP, DMP baselines) on LASA and the RAIL skills, with "
        "CSV and Markdown tables, box plots and qualitative figures.",
        epilog="Example: mccb evaluate all --protocol loo --out results-loo/",
    )
    p.add_argument("dataset", metavar="DATASET", help=f"one of {', '.join(DATASET_CHOICES)}")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the results (created if missing)")
    p.add_argument("--protocol", default="train", choices=PROTOCOLS,
                   help="train: fit on all demonstrations and reproduce each (the paper); "
                   "loo: leave one demonstration out, reproduce it (default: train)")
    p.add_argument("--rail-dir", metavar="DIR", default=None,
                   help=f"folder holding subject_5_{{{','.join(RAIL_SKILLS)}}}.mat (default: ${RAIL_DIR_ENV}, "
                   "else ../shared/data/rail beside the project)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes, one skill per task (default: min(2, CPU count)); "
                   "results are identical for any N")
    p.add_argument("--methods", default=",".join(METHODS), metavar="LIST",
                   help=f"comma-separated methods (default: all of {','.join(METHODS)})")
    p.add_argument("--shapes", default=None, metavar="LIST",
                   help="comma-separated LASA shapes to evaluate instead of all 25 (quick checks)")
    p.add_argument("--force", action="store_true", help="overwrite the results in an output folder that has some")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table on stdout")
    return p


def _split(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def existing_results(out: Path) -> list[str]:
    """Names of result files already in ``out`` (sorted)."""
    if not out.is_dir():
        return []
    names = {name for name in RESULT_FILES if (out / name).exists()}
    for pattern in FIGURE_PATTERNS:
        names.update(p.name for p in out.glob(pattern))
    return sorted(names)


def _check_dataset(name: str) -> list[str]:
    if name not in DATASET_CHOICES:
        close = difflib.get_close_matches(name.lower(), DATASET_CHOICES, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InvalidInputError(f"unknown dataset {name!r}{hint}; valid datasets: {', '.join(DATASET_CHOICES)}")
    return list(DATASETS) if name == "all" else [name]


def _rail_folder(rail_dir: str | None) -> tuple[Path, str]:
    """The folder the RAIL files are looked for in, and where that choice came from."""
    if rail_dir is not None:
        return Path(rail_dir).expanduser(), "--rail-dir"
    from mccb import datasets

    return datasets.default_rail_dir()


def _check_rail(skills: Sequence[str], rail_dir: str | None) -> str | None:
    """Check the RAIL files exist before any work starts; returns the folder to pass on."""
    if not skills:
        return rail_dir
    folder, source = _rail_folder(rail_dir)
    missing = [s for s in skills if not (folder / f"subject_5_{s}.mat").is_file()]
    if missing:
        what = "folder does not exist" if not folder.is_dir() else (
            "missing " + ", ".join(f"subject_5_{s}.mat" for s in missing))
        raise InvalidInputError(
            f"RAIL data not found: looked in {folder} (from {source}; {what}); pass --rail-dir DIR, "
            f"the folder holding subject_5_{{{','.join(RAIL_SKILLS)}}}.mat, or set {RAIL_DIR_ENV}"
        )
    return os.fspath(folder)


def _check_out(out: Path, force: bool) -> None:
    prepare_output_dir(out, force, existing_results(out))


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mccb evaluate`` with the arguments after ``evaluate``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"{PROG}: error: {exc} (see {PROG} --help)", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    try:
        return _run(args)
    except (InvalidInputError, ModuleNotFoundError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


def _run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    datasets = _check_dataset(args.dataset)
    methods = _split(args.methods)
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        raise InvalidInputError(f"unknown method(s) {', '.join(bad) or '(none given)'}; valid methods: "
                                f"{', '.join(METHODS)}")
    shapes = None if args.shapes is None else _split(args.shapes)
    if shapes is not None and "lasa" not in datasets:
        raise InvalidInputError("--shapes selects LASA shapes; use it with DATASET lasa or all")
    if args.workers is not None and args.workers < 1:
        raise InvalidInputError(f"--workers must be at least 1, got {args.workers}")
    rail_dir = _check_rail([d for d in datasets if d in RAIL_SKILLS], args.rail_dir)
    out = Path(args.out).expanduser()

    from mccb import __version__
    from mccb.evaluation import report
    from mccb.evaluation.runner import build_tasks, default_workers, run_tasks

    tasks = build_tasks(datasets, args.protocol, methods, rail_dir, shapes)
    _check_out(out, args.force)
    workers = default_workers() if args.workers is None else args.workers
    results = run_tasks(tasks, workers, progress=not args.quiet)

    for name in existing_results(out):  # only with --force (checked above)
        (out / name).unlink()
    scores = report.collect_scores(results)
    rows = report.summarize(scores)
    report.write_per_demo(out / "per_demo.csv", scores, args.protocol)
    report.write_summary_csv(out / "summary.csv", rows, args.protocol)
    report.write_weights(out / "weights.csv", report.collect_weights(results), args.protocol)
    if not args.no_plots:
        from mccb.evaluation.plots import write_figures

        write_figures(results, scores, args.protocol, out)
    wall = time.perf_counter() - t0
    text = report.summary_markdown(rows, results, args.protocol, wall, min(workers, len(tasks)), __version__)
    (out / "summary.md").write_text(text, encoding="utf-8")
    if not args.quiet:
        print(report.markdown_tables(rows, "###", report.dataset_counts(results)))
        print(f"Wall time {wall:.1f} s; results in {out}/")
    return 0

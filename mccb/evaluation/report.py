"""Tables of an evaluation: the CSV files and the Markdown summary.

Files (the ``protocol`` column only with ``--protocol loo``):

* ``per_demo.csv``: ``[protocol,]dataset,skill,demo,method,metric,value``, every score;
* ``summary.csv``: ``[protocol,]dataset,method,metric,mean,median,std,n``, one row
  per dataset, method and metric, over every demonstration of every skill of
  the dataset (LASA: 25 shapes x 7 demonstrations); ``std`` is the sample
  standard deviation (ddof = 1);
* ``weights.csv``: ``[protocol,]dataset,skill,[held_out,]alpha_<c>...,beta_<c>...,w_<c>...``,
  MCCB's weights per skill (per fold for leave-one-out);
* ``summary.md``: the summary as Markdown tables, and the wall time.

Floats are written with :func:`repr` (shortest round-trip form), so equal
files mean bit-identical numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from mccb.evaluation.protocol import DATASETS, METHODS, Score, SkillResult, WeightRecord, metric_names
from mccb.scoring import METRICS
from mccb.tables import markdown_table, write_csv

__all__ = [
    "SummaryRow",
    "PER_DEMO_COLUMNS",
    "SUMMARY_COLUMNS",
    "collect_scores",
    "collect_weights",
    "summarize",
    "write_per_demo",
    "write_summary_csv",
    "write_weights",
    "markdown_tables",
    "summary_markdown",
    "TABLES_BEGIN",
    "TABLES_END",
    "dataset_counts",
    "weights_columns",
    "metric_label",
    "method_label",
]

#: Comments around the tables in ``summary.md`` (invisible when rendered), for tools that copy them.
TABLES_BEGIN = "<!-- tables:begin -->"
TABLES_END = "<!-- tables:end -->"

PER_DEMO_COLUMNS: tuple[str, ...] = ("dataset", "skill", "demo", "method", "metric", "value")
SUMMARY_COLUMNS: tuple[str, ...] = ("dataset", "method", "metric", "mean", "median", "std", "n")



def metric_label(name: str) -> str:
    """A metric's column heading (from :data:`mccb.scoring.METRICS`)."""
    return METRICS[name].label


def method_label(name: str) -> str:
    """A method's row label (from :data:`mccb.methods.METHODS`)."""
    return METHODS[name].label


PROTOCOL_LABELS: dict[str, str] = {
    "train": "training protocol: fit on all demonstrations, reproduce each one",
    "loo": "leave-one-out: fit on the other demonstrations, reproduce the held-out one",
}


@dataclass(frozen=True)
class SummaryRow:
    """One row of ``summary.csv``."""

    dataset: str
    method: str
    metric: str
    mean: float
    median: float
    std: float
    n: int


def collect_scores(results: Iterable[SkillResult]) -> list[Score]:
    """All scores, in task order (datasets, skills), then demo, method, metric."""
    return [s for r in results for s in r.scores]


def collect_weights(results: Iterable[SkillResult]) -> list[WeightRecord]:
    """All weight records, in task order."""
    return [w for r in results for w in r.weights]


def summarize(scores: Sequence[Score]) -> list[SummaryRow]:
    """Mean, median, sample std and count per dataset, method and metric.

    Rows come in the order datasets (paper order), methods
    (:data:`~mccb.evaluation.protocol.METHODS`), metrics
    (:func:`~mccb.evaluation.protocol.metric_names`); only combinations that
    have scores appear.
    """
    groups: dict[tuple[str, str, str], list[float]] = {}
    for s in scores:
        groups.setdefault((s.dataset, s.method, s.metric), []).append(s.value)
    rows = []
    for dataset in DATASETS:
        for method in METHODS:
            for metric in metric_names(dataset):
                values = groups.get((dataset, method, metric))
                if not values:
                    continue
                v = np.asarray(values, dtype=float)
                std = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
                rows.append(SummaryRow(dataset, method, metric, float(np.mean(v)), float(np.median(v)), std, len(v)))
    return rows


def _write(path: Path, header: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    write_csv(path, header, rows)


def _protocol_prefix(protocol: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(extra header, extra values): the ``protocol`` column for leave-one-out only."""
    return (("protocol",), (protocol,)) if protocol != "train" else ((), ())


def write_per_demo(path: Path, scores: Sequence[Score], protocol: str) -> None:
    """Write ``per_demo.csv``."""
    head, pre = _protocol_prefix(protocol)
    _write(path, head + PER_DEMO_COLUMNS,
           (pre + (s.dataset, s.skill, s.demo, s.method, s.metric, s.value) for s in scores))


def write_summary_csv(path: Path, rows: Sequence[SummaryRow], protocol: str) -> None:
    """Write ``summary.csv``."""
    head, pre = _protocol_prefix(protocol)
    _write(path, head + SUMMARY_COLUMNS,
           (pre + (r.dataset, r.method, r.metric, r.mean, r.median, r.std, r.n) for r in rows))


def weights_columns(records: Sequence[WeightRecord], protocol: str) -> tuple[str, ...]:
    """Header of ``weights.csv``."""
    coords = records[0].coordinates if records else ("cartesian", "tangent", "laplacian")
    head, _ = _protocol_prefix(protocol)
    fold = ("held_out",) if protocol != "train" else ()
    return (head + ("dataset", "skill") + fold + tuple(f"alpha_{c}" for c in coords)
            + tuple(f"beta_{c}" for c in coords) + tuple(f"w_{c}" for c in coords))


def write_weights(path: Path, records: Sequence[WeightRecord], protocol: str) -> None:
    """Write ``weights.csv``: alpha, beta and w of MCCB per skill (per fold for leave-one-out)."""
    _, pre = _protocol_prefix(protocol)

    def row(w: WeightRecord) -> tuple[object, ...]:
        fold: tuple[object, ...] = (w.held_out,) if protocol != "train" else ()
        return pre + (w.dataset, w.skill) + fold + w.alpha + w.beta + w.w

    _write(path, weights_columns(records, protocol), (row(w) for w in records))


def _fmt(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.3g}"


def markdown_tables(rows: Sequence[SummaryRow], heading: str = "###", counts: dict[str, str] | None = None) -> str:
    """One Markdown table per dataset: a row per method, a column per metric.

    Cells are ``mean ± std, med median`` over every demonstration (the
    constraint error: its mean only); the lowest mean of
    each paper metric is in bold (not for the constraint error, which every
    MCCB preset meets to round-off).

    Args:
        rows: From :func:`summarize`.
        heading: Markdown heading prefix of each dataset's title.
        counts: dataset -> description of what was averaged, e.g. "25 shapes x 7 demonstrations".
    """
    out: list[str] = []
    by_key = {(r.dataset, r.method, r.metric): r for r in rows}
    for dataset in DATASETS:
        methods = [m for m in METHODS if any((dataset, m, k) in by_key for k in metric_names(dataset))]
        if not methods:
            continue
        metrics_ = [k for k in metric_names(dataset) if any((dataset, m, k) in by_key for m in methods)]
        best = {}
        for k in metrics_:
            if not METRICS[k].ranked:
                continue
            means = {m: by_key[(dataset, m, k)].mean for m in methods if (dataset, m, k) in by_key}
            best[k] = min(means, key=lambda m: means[m])
        title = f"{heading} {dataset}"
        if counts and dataset in counts:
            title += f" ({counts[dataset]})"
        table = []
        for m in methods:
            cells = []
            for k in metrics_:
                r = by_key.get((dataset, m, k))
                if r is None:
                    cell = ""
                elif METRICS[k].summary == "mean":
                    cell = f"{r.mean:.2g}"
                else:
                    cell = f"{_fmt(r.mean)} ± {_fmt(r.std)}, med {_fmt(r.median)}"
                cells.append(f"**{cell}**" if best.get(k) == m else cell)
            table.append((method_label(m), *cells))
        header = ("method", *(metric_label(k) for k in metrics_))
        out += [title, "", markdown_table(header, table, align=("---",) + ("---:",) * len(metrics_)), ""]
    return "\n".join(out)


def dataset_counts(results: Sequence[SkillResult]) -> dict[str, str]:
    """dataset -> "25 shapes × 7 demonstrations" or "6 demonstrations"."""
    skills: dict[str, list[SkillResult]] = {}
    for r in results:
        skills.setdefault(r.task.dataset, []).append(r)
    out = {}
    for dataset, rs in skills.items():
        n_demos = sorted({r.demos.shape[0] for r in rs})
        demos = "/".join(str(n) for n in n_demos)
        out[dataset] = f"{len(rs)} shapes × {demos} demonstrations" if dataset == "lasa" else f"{demos} demonstrations"
    return out


def summary_markdown(
    rows: Sequence[SummaryRow],
    results: Sequence[SkillResult],
    protocol: str,
    wall_time: float,
    workers: int,
    version: str,
) -> str:
    """The text of ``summary.md``."""
    datasets = [d for d in DATASETS if any(r.task.dataset == d for r in results)]
    lines = [
        f"# mccb evaluate: {', '.join(datasets)} ({protocol})",
        "",
        f"Protocol: {PROTOCOL_LABELS[protocol]}. 100 nodes, DTW alignment to demonstration 0, "
        "5-point moving average, 5 Gaussian components; every reproduction under its demonstration's "
        "start and goal (picking: also the via points at nodes 31 and 64) and scored against it.",
        "",
        TABLES_BEGIN,
        markdown_tables(rows, "##", dataset_counts(results)),
        TABLES_END,
        "",
        "Cells: mean ± sample standard deviation, and median, over every demonstration (LASA: of "
        "every shape); the lowest mean of each metric in bold. Units: LASA in the dataset's units, RAIL in "
        "metres (SSE and SEA squared). SSE, SEA: kinematic (time-aligned); DTWD, FD: geometric. "
        "Constraint error (mean only): largest distance to the start, goal and via points; the DMP does not "
        "enforce via points and meets its goal only approximately.",
        "",
        f"Wall time: {wall_time:.1f} s with {workers} worker{'s' if workers != 1 else ''} (mccb {version}).",
        "",
    ]
    return "\n".join(lines)

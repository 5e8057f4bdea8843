"""The verdict: whether a rollout is safe to try on the real arm, check by check.

===================================  ===========================================================
module                               what it holds
===================================  ===========================================================
:mod:`~sim.verdict.limits`           :class:`Limits`: every check's threshold, and why each default
:mod:`~sim.verdict.checks`           the registry of checks (:data:`CHECKS`): names, units, how
                                     each value is read and printed, the most-failed rule
:mod:`~sim.verdict.rollout_report`   :func:`build_report`: one rollout's report
                                     (``mccb.sim.report/2``), its figures and its checks
===================================  ===========================================================
"""

from __future__ import annotations

from sim.verdict.checks import (CHECKS, Check, evaluate, failure_counts, format_check, format_failed, most_failed,
                                register, verdict_line)
from sim.verdict.limits import DEFAULT_LIMITS, Limits
from sim.verdict.rollout_report import ViaTargets, build_report

__all__ = ["CHECKS", "Check", "register", "evaluate", "failure_counts", "most_failed", "format_check",
           "format_failed", "verdict_line", "Limits", "DEFAULT_LIMITS", "ViaTargets", "build_report"]

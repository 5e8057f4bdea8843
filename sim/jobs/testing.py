"""A lab's own CI: run a skill's scenes from a test and assert on the verdict, with a message that says what failed.

:func:`check_skill` does what ``mccb run`` does without writing a run folder -- learns the skill
from its demonstrations (or loads a learned ``skill.npz``), reproduces it in new scenes of a
seed, tracks each on the Panda -- and returns a :class:`SkillCheck` whose :attr:`~SkillCheck.passed`
a test asserts and whose :attr:`~SkillCheck.message` names every failed scene and its failed
checks (value and limit). Given a ``baseline`` (a ``mccb run`` folder), it runs the baseline's
scenes (its seed, scene count, placement and limits unless given) and passes when no scene
that passed there fails now: with the same seed the scenes are the same, so such a scene is
a regression (:mod:`sim.report.compare`). A pytest file::

    from sim.jobs.testing import check_skill

    def test_picking_succeeds_in_new_scenes():
        result = check_skill("picking", scenes=3, seed=0)
        assert result.passed, result.message

The scenes are scene 0 .. K-1 of ``seed`` (default 0, ``mccb run``'s), so ``mccb run SKILL --seed S
--scenes K`` shows the same scenes with their videos and report.html.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mccb.model import MCCB
from mccb.parallel import ExecutorSpec
from mccb.threads import single_threaded
from sim.api import RolloutSettings
from sim.exceptions import NotComparableError
from sim.jobs.demonstrations import embedded_path, load_demonstrations
from sim.jobs.planning import plan_scenes, planned_tasks
from sim.jobs.provenance import demonstrations_data, job_provenance
from sim.jobs.regression import planned_identity
from sim.jobs.run import learn_skill
from sim.jobs.worker import make_sim_executor, run_scenes
from sim.report.compare import RUN_METHOD, Comparison, Identity, Results, compare, differences, read_results
from sim.report.files import scene_files
from sim.report.junit import SceneCases, write_junit
from sim.skills.variations import DEFAULT_PLACEMENT, Placement
from sim.verdict.checks import format_failed
from sim.verdict.limits import Limits

__all__ = ["check_skill", "SkillCheck", "DEFAULT_SCENES", "DEFAULT_SEED"]

#: The scenes and seed of a check without a baseline: ``mccb run``'s defaults.
DEFAULT_SCENES = 10
DEFAULT_SEED = 0


@dataclass(frozen=True)
class SkillCheck:
    """What :func:`check_skill` found.

    Attributes:
        skill: the skill checked; seed, n_scenes: its scenes (scene k of ``seed``, k < ``n_scenes``).
        reports: each scene's report (``mccb.sim.report/2``: ``success``, ``checks``, ...).
        provenance: what it ran with (:func:`sim.jobs.provenance.job_provenance`).
        comparison: against the baseline, when one was given.
        seconds: each scene's rollout time (s).
        demos: the demonstrations file (``None``: the embedded ones).
    """

    skill: str
    seed: int
    n_scenes: int
    reports: tuple[dict[str, Any], ...]
    provenance: dict[str, Any]
    comparison: Comparison | None = None
    seconds: tuple[float, ...] = ()
    demos: str | None = None

    @property
    def failed_scenes(self) -> tuple[int, ...]:
        """The scenes whose verdict failed."""
        return tuple(k for k, r in enumerate(self.reports) if not r["success"])

    @property
    def success_rate(self) -> float:
        return 1.0 - len(self.failed_scenes) / self.n_scenes

    @property
    def passed(self) -> bool:
        """Every scene passed; with a baseline: no scene that passed there fails now."""
        return not self.failed_scenes if self.comparison is None else not self.comparison.regressed

    @property
    def message(self) -> str:
        """What failed: each failed scene with its failed checks (value and limit), or the regressions."""
        demos = "" if self.demos is None else f" --demos {self.demos}"
        rerun = f"mccb run {self.skill}{demos} --seed {self.seed} --scenes {self.n_scenes} shows them"
        if self.comparison is not None and self.comparison.regressed:
            return f"{self.skill}: regressed against the baseline (OLD: the baseline, NEW: this check; seed " \
                   f"{self.seed}; {rerun}):\n" + self.comparison.message
        if not self.failed_scenes:
            return f"{self.skill}: all {self.n_scenes} scenes of seed {self.seed} passed"
        lines = [f"{self.skill}: {len(self.failed_scenes)} of {self.n_scenes} scenes failed (seed {self.seed}; "
                 f"{rerun})" + ("; each failed in the baseline too" if self.comparison is not None else "") + ":"]
        for k in self.failed_scenes:
            failed = [f.strip() for f in format_failed(self.reports[k], indent="").splitlines()]
            lines.append(f"  {Path(scene_files(k)['json']).stem}: " + "; ".join(failed))
        return "\n".join(lines)

    def write_junit(self, path: str | os.PathLike) -> Path:
        """The scenes as a JUnit XML report (:mod:`sim.report.junit`), e.g. for a CI dashboard."""
        return write_junit(path, [SceneCases(self.skill, RUN_METHOD, self.reports, self.seconds or None)],
                           suite=f"check_skill {self.skill}", properties=self.provenance)


def _with_baseline(base: Results, scenes: int | None, seed: int | None, placement: Placement | None,
                   settings: RolloutSettings | None) -> tuple[int, int, Placement, RolloutSettings]:
    """What the baseline ran, where the caller did not say."""
    ident = base.identity
    recorded = ident.placement or {}
    placement = placement or Placement(**{k: v for k, v in recorded.items() if k in Placement.__dataclass_fields__})
    if settings is None:
        settings = RolloutSettings() if ident.limits is None else RolloutSettings(limits=Limits(**ident.limits))
    return (ident.n_scenes if scenes is None else scenes, ident.seed if seed is None else seed, placement, settings)


def check_skill(skill: str, *, demos: str | os.PathLike | None = None, model: "str | os.PathLike | Any | None" = None,
                scenes: int | None = None, seed: int | None = None, baseline: str | os.PathLike | None = None,
                settings: RolloutSettings | None = None, placement: Placement | None = None,
                workers: int | None = None) -> SkillCheck:
    """Run ``skill`` in new scenes and return the verdicts (see the module doc).

    Args:
        skill: a registered skill (``picking``, ``pressing``, ``pushing``, ...).
        demos: its demonstrations (RAIL ``.mat`` or ``.npz``); default the embedded ones. The new
            scenes are drawn around the scene they show.
        model: a learned skill to check instead of learning one (a ``skill.npz`` path or an
            :class:`mccb.MCCB`), fitted on these demonstrations' via nodes.
        scenes, seed: scenes 0 .. ``scenes`` - 1 of ``seed``; default the baseline's, else
            :data:`DEFAULT_SCENES` of seed :data:`DEFAULT_SEED` (``mccb run``'s).
        baseline: a ``mccb run`` folder of this skill to compare with.
        settings: the robot, limits and tracker (default: the baseline's limits, else the defaults).
        placement: how far the scenes' props and start move (default: the baseline's, else ``mccb run``'s).
        workers: processes to track on (default every core; the verdicts do not depend on it).

    Raises:
        SimInputError: a bad skill, file or setting (a ``ValueError``); NotComparableError: the
            check would not run the baseline's scenes, limits or robot (each named).
    """
    base = None if baseline is None else read_results(baseline, "baseline")
    if base is not None:
        scenes, seed, placement, settings = _with_baseline(base, scenes, seed, placement, settings)
    scenes = DEFAULT_SCENES if scenes is None else scenes
    seed = DEFAULT_SEED if seed is None else seed
    placement = DEFAULT_PLACEMENT if placement is None else placement
    settings = RolloutSettings() if settings is None else settings
    data = load_demonstrations(skill, demos)  # the skill and the file are checked first
    provenance = job_provenance(seed=seed, n_scenes=scenes, placement=placement, rollout=settings,
                                data=demonstrations_data({skill: embedded_path(skill) if demos is None else demos}))
    identity: Identity = planned_identity(provenance, [(skill, RUN_METHOD)])
    if base is not None:
        diffs = differences(base.identity, identity)[0]
        if diffs:
            raise NotComparableError(f"check_skill({skill!r}) would not be comparable with {base.where}: "
                                     + "; ".join(diffs))
    with make_sim_executor(ExecutorSpec("local", workers).capped(scenes)) as pool:
        with single_threaded():  # as mccb run: the same numbers on any machine load
            learned = learn_skill(data, executor=pool) if model is None else \
                MCCB.load(model) if isinstance(model, (str, os.PathLike)) else model
            plans = planned_tasks(learned, data, plan_scenes(data, scenes, seed, placement), settings)
        outcomes = run_scenes(pool, [p.task for p in plans])
    reports = tuple(o.report for o in outcomes)
    comparison = None
    if base is not None:
        this = Results(f"check_skill({skill!r})", "run", {(skill, RUN_METHOD): reports}, identity, provenance)
        comparison = compare(base, this)
    return SkillCheck(skill, seed, scenes, reports, provenance, comparison, tuple(o.seconds for o in outcomes),
                      None if demos is None else os.fspath(demos))

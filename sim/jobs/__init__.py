"""The jobs a user starts, and their settings: learn and validate a skill, benchmark, demonstrate.

===============================  =============================================================
module                           what it holds
===============================  =============================================================
:mod:`~sim.jobs.config`          :class:`RunConfig`, :class:`BenchmarkConfig`: a job's settings
:mod:`~sim.jobs.demonstrations`  :func:`load_demonstrations`: a skill's demonstrations, preprocessed
:mod:`~sim.jobs.planning`        :func:`plan_scenes`: a job's new scenes by seed, their targets,
                                 the reproductions and the workers' tasks
:mod:`~sim.jobs.worker`          what a worker process runs (:class:`SceneTask`)
:mod:`~sim.jobs.budget`          refusing up front a job that cannot fit in memory
:mod:`~sim.jobs.run`             ``mccb run``: :func:`run_skill`
:mod:`~sim.jobs.benchmark`       ``mccb benchmark sim``: :func:`benchmark`
:mod:`~sim.jobs.demonstrator`    ``mccb sim demonstrate``: :class:`Demonstrator`
:mod:`~sim.jobs.provenance`      :func:`job_provenance`: what a job's results were computed from
:mod:`~sim.jobs.regression`      ``--baseline DIR`` and ``--junit FILE``: a job as a CI gate
:mod:`~sim.jobs.testing`         :func:`check_skill`: a skill's scenes from a lab's own tests
===============================  =============================================================
"""

from __future__ import annotations

from sim.jobs.benchmark import BenchmarkRow, benchmark
from sim.jobs.config import BenchmarkConfig, RunConfig
from sim.jobs.demonstrations import DemonstrationSet, load_demonstrations
from sim.jobs.demonstrator import Demonstrator
from sim.jobs.planning import PlannedScene, SceneTargets, plan_scene, plan_scenes, reproduce_in_scene
from sim.jobs.provenance import job_provenance
from sim.jobs.run import RunResult, learn_skill, run_skill
from sim.jobs.testing import SkillCheck, check_skill
from sim.jobs.worker import SceneTask

__all__ = ["RunConfig", "BenchmarkConfig", "run_skill", "RunResult", "benchmark", "BenchmarkRow",
           "load_demonstrations", "DemonstrationSet", "plan_scene", "plan_scenes", "SceneTargets", "PlannedScene",
           "reproduce_in_scene", "learn_skill", "SceneTask", "Demonstrator", "job_provenance", "check_skill",
           "SkillCheck"]

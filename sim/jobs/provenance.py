"""What a job's results were computed from: its scenes, limits and robot, and the code that ran.

Every output of ``mccb run`` (``report.json``), ``mccb benchmark sim`` (``benchmark.json``) and
``mccb stress`` records the dict :func:`job_provenance` returns under ``"provenance"`` (schema
``mccb.sim.provenance/1``), so that two results can be compared like with like
(:mod:`sim.report.compare`):

===============  ==========================================================================
key              meaning
===============  ==========================================================================
``schema``       ``"mccb.sim.provenance/1"``
``seed``         the seed of the scenes: scene k of seed S is the same scene in every job
                 (:func:`sim.jobs.planning.plan_scene`)
``n_scenes``     the scenes per skill (and method)
``placement``    how far the scenes' props and start moved (:class:`~sim.skills.variations.Placement`)
``limits``       the verdict's limits (:class:`~sim.verdict.limits.Limits`)
``tracker``      the tracker's parameters (:class:`~sim.control.tracker.TrackerConfig`)
``robot``        ``{adapter, model, sha256, files, missing}``: the robot adapter and a SHA-256 of
                 its model files (:mod:`sim.robot.fingerprint`)
``environment``  mccb's version and git commit, Python, the platform and the versions of
                 :data:`SIM_DISTRIBUTIONS` (:func:`mccb.provenance.environment`)
``data``         the files the job learned from, each ``{name, sha256}``
                 (:func:`mccb.provenance.file_fingerprint`; :func:`demonstrations_data`)
===============  ==========================================================================

>>> p = job_provenance(seed=3, n_scenes=2)
>>> p["seed"], p["robot"]["adapter"], sorted(p["environment"]["packages"])
(3, 'embedded', ['dm_control', 'mink', 'mujoco', 'numpy'])
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any, Mapping

from mccb.provenance import environment, file_fingerprint
from sim.api import RolloutSettings
from sim.robot.fingerprint import fingerprint
from sim.skills.variations import DEFAULT_PLACEMENT, Placement

__all__ = ["job_provenance", "demonstrations_data", "PROVENANCE_SCHEMA", "SIM_DISTRIBUTIONS", "COMPARED"]

PROVENANCE_SCHEMA = "mccb.sim.provenance/1"
#: The distributions whose versions a simulated result depends on.
SIM_DISTRIBUTIONS = ("mujoco", "mink", "dm_control", "numpy")
#: The keys that must agree for two jobs' scenes to be the same scenes (:mod:`sim.report.compare`).
COMPARED = ("seed", "n_scenes", "placement", "limits", "robot")


def demonstrations_data(files: Mapping[str, "str | os.PathLike"]) -> dict[str, Any]:
    """``{"demonstrations": {skill: {name, sha256}}}``: the provenance's ``data`` of a job learning from ``files``."""
    return {"demonstrations": {skill: file_fingerprint(path) for skill, path in files.items()}}


def job_provenance(*, seed: int, n_scenes: int, placement: Placement = DEFAULT_PLACEMENT,
                   rollout: RolloutSettings | None = None, data: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The provenance of a job of ``n_scenes`` scenes of ``seed`` (see the module doc).

    Args:
        seed, n_scenes: which scenes (scene k of seed S, k < n_scenes).
        placement: how the scenes were drawn.
        rollout: the robot, limits and tracker every scene ran with (``None``: the defaults).
        data: what the job learned from (e.g. :func:`demonstrations_data`), recorded as given.

    Raises:
        RobotModelError: the robot cannot be found (before any work starts).
    """
    rollout = RolloutSettings() if rollout is None else rollout
    return {
        "schema": PROVENANCE_SCHEMA,
        "seed": int(seed),
        "n_scenes": int(n_scenes),
        "placement": dataclasses.asdict(placement),
        "limits": rollout.limits.to_dict(),
        "tracker": dataclasses.asdict(rollout.tracker),
        "robot": fingerprint(rollout.robot).to_dict(),
        "environment": environment(SIM_DISTRIBUTIONS),
        "data": dict(data or {}),
    }

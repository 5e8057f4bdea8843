"""Resource budget of a simulated job: refuse up front what cannot fit in memory.

A rollout keeps arrays per control step (:meth:`sim.control.tracker.Tracker.plan` and
:meth:`~sim.control.tracker.Tracker.rollout`: times, targets, planned joints and velocities,
reference and achieved tool positions, achieved joints: 31 float64), so a trajectory of
``duration`` seconds needs about

.. math:: B = \\left\\lceil \\frac{d + t_\\text{settle}}{\\Delta t} \\right\\rceil \\cdot b_\\text{step}

bytes, with :math:`\\Delta t` the control period and :math:`b_\\text{step}`
(:data:`BYTES_PER_CONTROL_STEP`) the bytes per step with headroom for the report's time
series. A run of K scenes keeps, besides one rollout at a time, each scene's report
(:data:`BYTES_PER_SCENE_REPORT`). The limit is half the memory available now.
"""

from __future__ import annotations

from mccb.validation import available_memory
from sim.control.tracker import TrackerConfig
from sim.exceptions import SimInputError

__all__ = ["BYTES_PER_CONTROL_STEP", "BYTES_PER_SCENE_REPORT", "MEMORY_FRACTION", "available_memory",
           "rollout_bytes", "check_budget"]

#: Bytes kept per control step of a rollout (31 float64 arrays' rows, with headroom).
BYTES_PER_CONTROL_STEP = 8 * 48
#: Bytes a finished scene's report and reproduction keep in memory until report.json is written.
BYTES_PER_SCENE_REPORT = 256 * 1024
#: Fraction of the available memory a job may plan to use.
MEMORY_FRACTION = 0.5


def rollout_bytes(duration: float) -> tuple[float, float]:
    """``(control steps, bytes)`` of a rollout of ``duration`` seconds."""
    cfg = TrackerConfig()
    steps = (float(duration) + cfg.settle_time) / cfg.control_dt
    return steps, steps * BYTES_PER_CONTROL_STEP


def check_budget(duration: float, scenes: int = 1, what: str = "--duration") -> None:
    """Raise :class:`~sim.exceptions.SimInputError` with the estimate and the limit if it cannot fit.

    Args:
        duration: Seconds one rollout tracks.
        scenes: Rollouts whose reports are kept (one rollout's arrays at a time).
        what: What the user set, for the message (``--duration``, ``--scenes``, a demonstrations file).
    """
    steps, per_rollout = rollout_bytes(duration)
    need = per_rollout + int(scenes) * BYTES_PER_SCENE_REPORT
    limit = MEMORY_FRACTION * available_memory()
    if need > limit:
        rate = 1.0 / TrackerConfig().control_dt
        raise SimInputError(
            f"{what}: {scenes} scene(s) of {duration:g} s need about {need / 1e9:.3g} GB ({steps:.3g} control "
            f"steps at {rate:g} Hz x {BYTES_PER_CONTROL_STEP} B, plus {BYTES_PER_SCENE_REPORT // 1024} KiB per "
            f"scene report), more than the limit of {limit / 1e9:.3g} GB (half the available memory)")

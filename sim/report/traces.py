"""Per-tick traces of a rollout for plots: paths, tracking error, contact forces over time.

:func:`trace_arrays` gathers, from a :class:`~sim.control.tracker.Rollout`, the rollout's times
and paths and, every control tick, the largest normal force of a single contact between
the robot and the props, and between the robot and the table (N): the tracker's contact
watches measure them (:attr:`~sim.control.tracker.Rollout.contact_force`), the same quantity
whose maximum over the rollout the report gives as ``contacts[...]["max_normal_force_n"]``.
They are written to ``scene_XX_trace.npz``:

====================  =============================================================
array                 meaning
====================  =============================================================
``times``             control tick times (s), shape (n,)
``planned``           commanded tool-centre position, Panda base frame (m), (n, 3)
``achieved``          achieved tool-centre position, base frame (m), (n, 3)
``planned_skill``     ``planned`` in the skill frame, (n, 3)
``achieved_skill``    ``achieved`` in the skill frame, (n, 3)
``tracking_error``    ``|achieved - planned|`` (m), (n,)
``force_props``       largest robot-prop contact normal force per tick (N), (n,)
``force_table``       largest robot-table contact normal force per tick (N), (n,)
``duration``          duration of the commanded trajectory (s), scalar
====================  =============================================================
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

__all__ = ["trace_arrays", "load_trace", "encode_trace"]

#: The tracker's contact watches (:meth:`sim.control.tracker.Tracker.rollout`) behind each force.
_WATCHES = {"force_props": ("hand_props", "arm_props"), "force_table": ("hand_table", "arm_table")}


def trace_arrays(rollout, layout) -> dict[str, np.ndarray]:
    """The trace (see module doc) of ``rollout`` (a :class:`~sim.control.tracker.Rollout`) in ``layout``'s scene."""
    n, cf = len(rollout.times), rollout.contact_force
    forces = {}
    for name, (hand, arm) in _WATCHES.items():  # the hand's contacts and the rest of the arm's
        forces[name] = np.maximum(cf[hand], cf[arm]) if hand in cf else np.zeros(n)
    return {
        "times": np.asarray(rollout.times, float),
        "planned": np.asarray(rollout.planned, float),
        "achieved": np.asarray(rollout.achieved, float),
        "planned_skill": layout.frame.from_base(rollout.planned),
        "achieved_skill": layout.frame.from_base(rollout.achieved),
        "tracking_error": np.linalg.norm(rollout.achieved - rollout.planned, axis=1),
        "force_props": forces["force_props"],
        "force_table": forces["force_table"],
        "duration": np.asarray(float(rollout.duration)),
    }


def encode_trace(trace: dict[str, np.ndarray]) -> bytes:
    """``trace`` as the bytes of its compressed ``.npz`` file (what :func:`load_trace` reads).

    A worker encodes the traces of the scenes it tracked, so the compression runs on the
    pool beside the other rollouts instead of in the calling process after them.
    """
    buf = io.BytesIO()
    np.savez_compressed(buf, **trace)
    return buf.getvalue()


def load_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trace written by :func:`sim.report.html.save_scene` (the arrays of :func:`trace_arrays`)."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}

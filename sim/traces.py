"""Per-tick traces of a rollout for plots: paths, tracking error, contact forces over time.

:class:`TraceRecorder` is a tracker ``on_tick`` listener (see
:meth:`sim.tracker.Tracker.rollout`) that records, every control tick, the largest normal
force of a single contact between the robot and the props, and between the robot and the
table (N), the same quantity whose maximum over the rollout the report gives as
``contacts[...]["max_normal_force_n"]``. :meth:`TraceRecorder.save` writes it with the
rollout's times and paths to ``scene_XX_trace.npz``:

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

from pathlib import Path

import mujoco
import numpy as np

__all__ = ["TraceRecorder", "load_trace", "encode_trace"]


class TraceRecorder:
    """Records per-tick contact forces of a rollout in ``scene`` (an ``on_tick`` listener)."""

    def __init__(self, scene):
        m, idx = scene.model, scene.index
        self.scene = scene
        robot = {int(g) for g in idx.arm_geoms} | {int(g) for g in idx.hand_geoms}
        self._table = m.geom("table").id
        world = {self._table, m.geom("floor").id}
        props = [g for g in range(m.ngeom) if g not in robot and g not in world
                 and (m.geom_contype[g] or m.geom_conaffinity[g])]
        self.force_props: np.ndarray | None = None
        self.force_table: np.ndarray | None = None
        self._f = np.zeros(6)
        # geom lookups: is geom g the robot's, a prop's?
        self._is_robot = np.zeros(m.ngeom, bool)
        self._is_robot[sorted(robot)] = True
        self._is_prop = np.zeros(m.ngeom, bool)
        self._is_prop[props] = True

    def on_tick(self, k: int, t: float, rollout) -> None:
        if self.force_props is None or len(self.force_props) != len(rollout.times):
            self.force_props = np.zeros(len(rollout.times))
            self.force_table = np.zeros(len(rollout.times))
        m, d = self.scene.model, self.scene.data
        fp = ft = 0.0
        if d.ncon:
            # robot-table and robot-prop contacts that touch (not excluded, dist <= 0),
            # sorted by arrays; the force is computed only for those
            c = d.contact
            g1, g2 = c.geom1, c.geom2
            first = self._is_robot[g1]
            other = np.where(first, g2, g1)
            counted = (first | self._is_robot[g2]) & (c.exclude == 0) & ~(c.dist > 0)
            table = counted & (other == self._table)
            for i in np.flatnonzero(table | (counted & self._is_prop[other])):
                mujoco.mj_contactForce(m, d, int(i), self._f)
                f = abs(float(self._f[0]))
                if table[i]:
                    ft = max(ft, f)
                else:
                    fp = max(fp, f)
        self.force_props[k] = fp
        self.force_table[k] = ft

    def arrays(self, rollout, layout) -> dict[str, np.ndarray]:
        """The trace (see module doc) of ``rollout`` in ``layout``'s scene."""
        n = len(rollout.times)
        fp = self.force_props if self.force_props is not None else np.zeros(n)
        ft = self.force_table if self.force_table is not None else np.zeros(n)
        return {
            "times": np.asarray(rollout.times, float),
            "planned": np.asarray(rollout.planned, float),
            "achieved": np.asarray(rollout.achieved, float),
            "planned_skill": layout.frame.from_base(rollout.planned),
            "achieved_skill": layout.frame.from_base(rollout.achieved),
            "tracking_error": np.linalg.norm(rollout.achieved - rollout.planned, axis=1),
            "force_props": np.asarray(fp, float),
            "force_table": np.asarray(ft, float),
            "duration": np.asarray(float(rollout.duration)),
        }

    def save(self, path: str | Path, rollout, layout) -> Path:
        """Write the trace to ``path`` (``.npz``, compressed)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".part.npz")
        np.savez_compressed(tmp, **self.arrays(rollout, layout))
        tmp.replace(path)
        return path


def encode_trace(trace: dict[str, np.ndarray]) -> bytes:
    """``trace`` as the bytes of its compressed ``.npz`` file (what :func:`load_trace` reads).

    A worker encodes the traces of the scenes it tracked, so the compression runs on the
    pool beside the other rollouts instead of in the calling process after them.
    """
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **trace)
    return buf.getvalue()


def load_trace(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trace written by :meth:`TraceRecorder.save`."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}

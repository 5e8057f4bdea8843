"""Contacts between sets of geoms, watched every control tick: time in contact and peak normal force.

The tracker watches four pairs of geom sets (hand and arm against the table and the props);
each :class:`ContactWatch` counts the ticks with a contact between its two sets and keeps
the largest normal force of one contact, what the report's ``contacts`` and the verdict's
``contact_force`` check read. :class:`ContactWatches` updates them all from one pass over a
tick's contacts.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["ContactWatch", "ContactWatches"]


class ContactWatch:
    """Counts control ticks with contacts between two geom sets and their peak normal force."""

    def __init__(self, name: str, a: set[int], b: set[int]):
        self.name, self.a, self.b = name, a, b
        self.ticks = 0
        self.first_time: float | None = None
        self.max_force = 0.0

    def summary(self, control_dt: float) -> dict:
        first = None if self.first_time is None else round(self.first_time, 4)
        return {"in_contact_s": round(self.ticks * control_dt, 4), "first_contact_time_s": first,
                "max_normal_force_n": round(self.max_force, 3)}


class ContactWatches:
    """Updates several :class:`ContactWatch` from one pass over a tick's contacts.

    ``pairs[g1, g2]`` has bit w set when geoms g1 and g2 are a pair of watch w, so a
    tick's contacts are sorted into watches by one table lookup, and the contact force
    is computed only for the contacts some watch counts: the same numbers as a loop over
    the contacts per watch, in 11.7 us a tick against 21.6 us (a pressing rollout).
    Each tick's largest force per watch is returned too: the rollout keeps them
    (:attr:`Rollout.contact_force`, what :mod:`sim.report.traces` plots).
    """

    def __init__(self, n_geoms: int, watches: list[ContactWatch]):
        self.watches = watches
        self.pairs = np.zeros((n_geoms, n_geoms), dtype=np.uint8)
        for w, watch in enumerate(watches):
            a, b = np.zeros(n_geoms, bool), np.zeros(n_geoms, bool)
            a[list(watch.a)] = True
            b[list(watch.b)] = True
            self.pairs[np.outer(a, b) | np.outer(b, a)] |= np.uint8(1 << w)
        self._force = np.zeros(6)

    def _codes(self, data: mujoco.MjData) -> np.ndarray | None:
        """Each contact's watch bits, 0 where excluded or not touching yet; None when no watch counts one."""
        if data.ncon == 0:
            return None
        c = data.contact
        codes = self.pairs[c.geom1, c.geom2]
        codes[(c.exclude != 0) | (c.dist > 0)] = 0
        return codes if codes.any() else None

    def peaks(self, model: mujoco.MjModel, data: mujoco.MjData, codes: np.ndarray | None = None) -> np.ndarray:
        """The largest normal force (N) of a contact of each watch now (0 where it has none)."""
        peaks = np.zeros(len(self.watches))
        codes = self._codes(data) if codes is None else codes
        if codes is None:
            return peaks
        for k in np.flatnonzero(codes):
            mujoco.mj_contactForce(model, data, int(k), self._force)
            f = float(abs(self._force[0]))
            for w in range(len(self.watches)):
                if codes[k] >> w & 1:
                    peaks[w] = max(peaks[w], f)
        return peaks

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> np.ndarray:
        """Count this tick at time ``t`` in the watches; return :meth:`peaks`."""
        codes = self._codes(data)
        if codes is None:
            return np.zeros(len(self.watches))
        peaks = self.peaks(model, data, codes)
        touching = np.bitwise_or.reduce(codes)
        for w, watch in enumerate(self.watches):
            if touching >> w & 1:
                watch.max_force = max(watch.max_force, float(peaks[w]))
                watch.ticks += 1
                if watch.first_time is None:
                    watch.first_time = t
        return peaks

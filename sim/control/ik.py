"""One differential-IK step: mink's quadratic program, assembled lean and solved by DAQP.

At every call :func:`mink.solve_ik` builds (``mink.build_ik``) and solves

.. math::

    \\min_{\\Delta q}\\; \\tfrac12 \\Delta q^T H \\Delta q + c^T \\Delta q
    \\quad\\text{s.t.}\\quad G\\,\\Delta q \\le h,

    H = W^T W + (\\lambda + \\textstyle\\sum_i \\mu_i) I, \\qquad c = -W^T e,

from the tasks' weighted residuals :math:`(W_i, e_i, \\mu_i)` stacked into
:math:`(W, e)` and the limits' inequalities stacked into :math:`(G, h)`, and returns
:math:`v = \\Delta q / dt`. It wraps them in a ``qpsolvers.Problem`` and reaches DAQP
through qpsolvers' checks and conversions: about a third of a step of the tracker's
IK went to that glue, not to the kinematics or the solver.

:class:`IKStep` computes the same thing with less of it: the tasks' residuals and
the collision limit's rows come from mink as before; the joint-position rows
(:class:`mink.ConfigurationLimit`: :math:`-(q - q_{min}) \\le \\Delta q \\le q_{max} - q`,
times its gain) are computed from arrays prepared once, since for hinge and slide
joints ``mj_differentiatePos`` is a plain difference; rows that do not depend on the
configuration (:class:`ConstantVelocityLimit`) are stacked once; and
``daqp.solve`` gets the arrays qpsolvers would give it. The operations are the same
ones in the same order, so the step is **equal bit for bit** to ``mink.solve_ik(...,
"daqp", ...)`` (``tests/test_ik.py`` checks it on random configurations, with the
collision rows active and not); the tracker's IK plan is 1.5x to 1.7x faster with it
(``scripts/bench_sim.py``: 142 against 238 us a control tick on the embedded Panda, the
tick's kinematics included).
The one thing left out is ``Configuration.check_limits``, which with mink's default
``safety_break=False`` only writes a debug log line.

Any other solver goes through :func:`mink.solve_ik` unchanged; a
:class:`mink.ConfigurationLimit` over ball or free joints, and any other limit, gives
its rows itself, as in mink.

>>> import mujoco, numpy as np
>>> xml = '<mujoco><worldbody><body><joint name="j" range="-1 1"/><geom size=".1"/>'\\
...       '<site name="s" pos="0 .5 0"/></body></worldbody></mujoco>'
>>> model = mujoco.MjModel.from_xml_string(xml)
>>> cfg = mink.Configuration(model)
>>> task = mink.FrameTask("s", "site", position_cost=1.0, orientation_cost=0.0)
>>> task.set_target(mink.SE3.from_translation(np.array([0.0, 0.4, 0.3])))
>>> limits = [mink.ConfigurationLimit(model)]
>>> step = IKStep(cfg, [task], limits, damping=1e-3)
>>> v = step(0.01)
>>> bool(np.array_equal(v, mink.solve_ik(cfg, [task], 0.01, "daqp", damping=1e-3, limits=limits)))
True
"""

from __future__ import annotations

from ctypes import c_int
from typing import Sequence

import daqp
import mink
import mujoco
import numpy as np

__all__ = ["IKStep", "ConstantVelocityLimit"]

#: What qpsolvers gives DAQP for "no lower bound" on a row of ``G dq <= h``.
_NO_LOWER = -1e30
_PLAIN_JOINTS = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


class ConstantVelocityLimit(mink.VelocityLimit):
    """mink's :class:`~mink.VelocityLimit`, its constraint built once per ``dt``.

    :math:`-v_{max}\\,dt \\le \\Delta q \\le v_{max}\\,dt` does not depend on the
    configuration, so the same ``(G, h)`` serves every IK step (mink rebuilds it each
    step); the QP, and so every IK step, is unchanged.
    """

    def __init__(self, model: mujoco.MjModel, velocities: dict[str, float]):
        super().__init__(model, velocities)
        self._by_dt: dict[float, mink.Constraint] = {}

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> mink.Constraint:
        constraint = self._by_dt.get(dt)
        if constraint is None:
            constraint = self._by_dt[dt] = super().compute_qp_inequalities(configuration, dt)
            for a in (constraint.G, constraint.h):
                if a is not None:
                    a.setflags(write=False)  # shared by every step: nothing may change it
        return constraint


class _JointRows:
    """The rows of a :class:`mink.ConfigurationLimit` over hinge and slide joints only.

    mink: ``G = [P; -P]``, ``h = [gain (q_max - q)[I]; gain (q - q_min)[I]]`` where
    ``q_max - q`` is ``mj_differentiatePos(dt=1)``, for these joints ``(q_max - q) / 1``.
    """

    def __init__(self, limit: mink.ConfigurationLimit):
        m = limit.model
        self.gain = limit.gain
        I = np.asarray(limit.indices, int)
        # dof i of a hinge/slide joint has its qpos at jnt_qposadr + (i - jnt_dofadr) = jnt_qposadr
        jnt = m.dof_jntid[I]
        self.qadr = m.jnt_qposadr[jnt]
        self.upper = np.asarray(limit.upper)[self.qadr]
        self.lower = np.asarray(limit.lower)[self.qadr]
        self.G = np.vstack([limit.projection_matrix, -limit.projection_matrix])
        self.G.setflags(write=False)

    def h(self, q: np.ndarray) -> np.ndarray:
        qi = q[self.qadr]
        return np.concatenate([self.gain * (self.upper - qi), self.gain * (qi - self.lower)])

    @staticmethod
    def applies(limit: mink.Limit) -> bool:
        """A ConfigurationLimit whose rows are all of limited hinge and slide joints."""
        if type(limit) is not mink.ConfigurationLimit or getattr(limit, "projection_matrix", None) is None:
            return False
        m = limit.model
        ball = int(mujoco.mjtJoint.mjJNT_BALL)
        if any(m.jnt_limited[j] and m.jnt_type[j] == ball for j in range(m.njnt)):
            return False  # mink adds a row per limited ball joint
        types = m.jnt_type[m.dof_jntid[np.asarray(limit.indices, int)]]
        return bool(np.isin(types, _PLAIN_JOINTS).all())


class IKStep:
    """``step(dt)`` is ``mink.solve_ik(configuration, tasks, dt, "daqp", damping, limits=limits)``.

    Args:
        configuration: the mink configuration the step reads (not changed by the step).
        tasks: mink tasks; their targets may change between steps.
        limits: mink limits, in the order mink would stack them.
        damping: the Levenberg-Marquardt damping added to :math:`H`'s diagonal.
        solver: ``"daqp"`` takes the lean path; any other goes to :func:`mink.solve_ik`.

    Raises (when called):
        mink.NoSolutionFound: DAQP found no solution, as :func:`mink.solve_ik` raises.
    """

    def __init__(self, configuration: mink.Configuration, tasks: Sequence[mink.Task],
                 limits: Sequence[mink.Limit], damping: float, solver: str = "daqp"):
        self.configuration, self.tasks, self.limits = configuration, list(tasks), list(limits)
        self.damping, self.solver = damping, solver
        # the lean path needs the tasks' residuals (mink >= 1.3 has them; else mink.solve_ik)
        self.lean = solver == "daqp" and all(hasattr(t, "compute_qp_residual") for t in self.tasks)
        self._rows = [(_JointRows(lim) if _JointRows.applies(lim) else lim) for lim in self.limits]
        nv = configuration.model.nv
        self._diag = np.arange(nv) * (nv + 1)
        self._sense: dict[int, np.ndarray] = {}
        self._lower: dict[int, np.ndarray] = {}
        if self.lean:
            self._daqp = daqp.solve

    def __call__(self, dt: float) -> np.ndarray:
        if not self.lean:
            return mink.solve_ik(self.configuration, self.tasks, dt, self.solver, damping=self.damping,
                                 limits=self.limits)
        H, c = self._objective()
        G, h = self._inequalities(dt)
        if G is None:
            x, _, exitflag, _ = self._daqp(H, c, np.zeros((0, c.size)), np.zeros(0), np.zeros(0),
                                           np.zeros(0, dtype=c_int))
        else:
            m = len(h)
            lower, sense = self._lower.get(m), self._sense.get(m)
            if lower is None:
                lower = self._lower[m] = np.full(m, _NO_LOWER)
                sense = self._sense[m] = np.zeros(m, dtype=c_int)
            x, _, exitflag, _ = self._daqp(H, c, G, h, lower, sense)
        if exitflag <= 0:
            raise mink.NoSolutionFound(self.solver)
        return x / dt

    def _objective(self) -> tuple[np.ndarray, np.ndarray]:
        """mink's ``_compute_qp_objective``: :math:`H = W^T W + (\\lambda + \\sum\\mu_i) I`, :math:`c = -e^T W`."""
        cfg = self.configuration
        jacobians, errors, dense = [], [], []
        mu_total = 0.0
        for task in self.tasks:
            residual = task.compute_qp_residual(cfg)
            if residual is None:
                dense.append(task.compute_qp_objective(cfg))
            else:
                jacobians.append(residual[0])
                errors.append(residual[1])
                mu_total += residual[2]
        if jacobians:
            W = np.vstack(jacobians)
            H = W.T @ W
            c = -(np.concatenate(errors) @ W)
        else:
            nv = cfg.model.nv
            H, c = np.zeros((nv, nv)), np.zeros(nv)
        H.flat[self._diag] += self.damping + mu_total
        if dense:
            H_dense, c_dense = dense[0]
            for H_task, c_task in dense[1:]:
                H_dense, c_dense = H_dense + H_task, c_dense + c_task
            H += H_dense
            c += c_dense
        return H, c

    def _inequalities(self, dt: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The limits' rows, stacked in their order (mink's ``_compute_qp_inequalities``)."""
        Gs, hs = [], []
        q = self.configuration.data.qpos
        for rows in self._rows:
            if isinstance(rows, _JointRows):
                Gs.append(rows.G)
                hs.append(rows.h(q))
                continue
            inequality = rows.compute_qp_inequalities(self.configuration, dt)
            if not inequality.inactive:
                Gs.append(inequality.G)
                hs.append(inequality.h)
        if not Gs:
            return None, None
        return np.vstack(Gs), np.hstack(hs)

"""Track a timed Cartesian tool path with the Panda: mink differential IK + position servos.

Pipeline (all in the Panda base frame):

1. **Start pose.** Differential IK is iterated from the robot's home pose until the tool
   centre point (TCP) sits at the trajectory's first node, tool pointing down; the arm is
   placed there at rest.
2. **Joint reference.** Every control tick :math:`t_k = k\\,\\Delta t_c` the commanded TCP
   position :math:`x^*(t_k)` (cubic spline, :class:`~sim.control.trajectory.TimedTrajectory`) is
   the target of one mink step on a kinematic copy of the arm and table, solving

   .. math::

       \\min_{\\dot q}\\; \\|J_p \\dot q - e_p/\\Delta t_c\\|^2_{W_p}
       + \\|J_R \\dot q - e_R/\\Delta t_c\\|^2_{W_R}
       + \\|\\dot q - (q_h - q)/\\Delta t_c\\|^2_{W_h} + \\lambda\\|\\dot q\\|^2

   subject to joint position limits (``ConfigurationLimit``), Franka's velocity limits
   (``VelocityLimit``) and a minimum distance between the hand and the table
   (``CollisionAvoidanceLimit``). :math:`e_p` is the TCP position error and :math:`e_R`
   the orientation error to "tool pointing down" (TCP ``z`` along world ``-z``, yaw of the
   home pose) from a ``FrameTask`` on the ``tcp`` site; :math:`q_h` the home posture
   (``PostureTask``). Integrating :math:`\\dot q` gives :math:`q_{ref}(t_k)`.
3. **Servo.** The joint position actuators (``kp``, ``kv``) get
   :math:`u = q_{ref} + (k_v / k_p)\\,\\dot q_{ref}`, linearly interpolated between ticks;
   the velocity term cancels the servo's steady lag :math:`(k_v/k_p)\\dot q` so the arm
   tracks a moving reference.
4. **Physics.** MuJoCo steps the full scene (props, contacts, welds); after every tick the
   achieved TCP position is recorded and the skill's monitor is called.

Example::

    >>> import numpy as np
    >>> from sim.scene.scene import Scene
    >>> from sim.control.trajectory import TimedTrajectory
    >>> scene = Scene()
    >>> X = np.stack([np.linspace(0.35, 0.55, 30), np.zeros(30), np.full(30, 0.3)], 1)
    >>> rollout = Tracker(scene).rollout(TimedTrajectory(X, duration=1.0))
    >>> bool(np.abs(rollout.achieved[-1] - X[-1]).max() < 0.01)
    True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import mink
import mujoco
import numpy as np

from sim.control.contacts import ContactWatch, ContactWatches
from sim.control.ik import ConstantVelocityLimit, IKStep
from sim.control.online import SwitchedPath
from sim.control.trajectory import TimedTrajectory
from sim.robot.collision import SelfCollisionSummary
from sim.robot.home import TOOL_DOWN
from sim.scene.scene import Scene

__all__ = ["Tracker", "TrackerConfig", "Rollout", "JointPlan", "TOOL_DOWN"]

#: The tool pointing down, x forward (:data:`sim.robot.home.TOOL_DOWN`, which the robot's home pose is made to
#: hold) as mink's rotation, converted once (not at every control tick's target).
_TOOL_DOWN_SO3 = mink.SO3.from_matrix(TOOL_DOWN)

_WARNINGS = {int(v): k for k, v in mujoco.mjtWarning.__members__.items() if k != "mjNWARNING"}


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters (SI units)."""

    #: Control (IK and servo target) period (s).
    control_dt: float = 0.01
    #: Time the arm holds the last node after the trajectory ends (s).
    settle_time: float = 0.3
    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 2e-3
    #: Levenberg-Marquardt damping of the IK least squares.
    damping: float = 1e-3
    #: Minimum hand-table distance kept by the IK (m).
    table_clearance: float = 0.005
    #: QP solver used by mink.
    solver: str = "daqp"
    #: A node is unreachable when the IK reference misses it by more than this (m).
    reach_tolerance: float = 0.01
    #: IK iterations allowed to bring the tool to the start node.
    start_iterations: int = 400
    #: A plan starts where the IK is at rest (every joint's step below this, rad/s): the start pose
    #: meets the tool's orientation too, so the first tick commands no jump (libfranka wants a
    #: motion to leave rest smoothly). At most ``start_iterations`` more IK steps are taken.
    start_rest_velocity: float = 1e-3


@dataclass
class JointPlan:
    """The kinematic reference: per control tick time, joint angles and velocities, TCP."""

    times: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tcp: np.ndarray
    target: np.ndarray
    start_error: float
    #: The IK model's whole configuration (``configuration.q``) after each tick: the IK's state, from
    #: which :meth:`Tracker.rollout_online` resumes it when the path switches.
    ik_q: np.ndarray | None = None


@dataclass
class Rollout:
    """What happened in a tracked rollout (base frame, SI units), one row per control tick."""

    times: np.ndarray
    planned: np.ndarray
    achieved: np.ndarray
    reference_tcp: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    duration: float
    start_error: float
    joint_ranges: np.ndarray
    warnings: dict[str, int] = field(default_factory=dict)
    unstable: bool = False
    contacts: dict[str, dict] = field(default_factory=dict)
    #: Arm joint velocities (rad/s), one row per tick, and Franka's limits (7,).
    qd: np.ndarray | None = None
    velocity_limits: np.ndarray | None = None
    #: Limited joints of the props (e.g. a peg's slide): name -> largest excursion past its
    #: range (m or rad, >= 0) over the rollout.
    prop_end_stops: dict[str, float] = field(default_factory=dict)
    #: Per contact watch (the keys of ``contacts``), the largest normal force (N) of one of
    #: its contacts at each tick, one row per tick (0 without contact).
    contact_force: dict[str, np.ndarray] = field(default_factory=dict)
    #: The plan's commanded joint velocities (rad/s), one row per tick (:attr:`JointPlan.qd`).
    qd_ref: np.ndarray | None = None
    #: The deepest overlap of two robot geoms over the achieved configurations
    #: (:class:`sim.robot.collision.SelfCollisionSummary`), ``None`` when not looked for.
    self_collision: SelfCollisionSummary | None = None

    def max_velocity_ratio(self) -> float:
        """Largest ``|qd_i| / qd_max_i`` of an arm joint over the rollout (1 = at the limit)."""
        if self.qd is None or self.velocity_limits is None or not len(self.qd):
            return 0.0
        ratio = np.abs(self.qd) / np.asarray(self.velocity_limits)[None, :]
        return float(np.nanmax(ratio)) if np.isfinite(ratio).any() else float("inf")

    def max_joint_limit_violation(self) -> float:
        """Largest excursion (rad) of an arm joint beyond its limits over the rollout."""
        lo, hi = self.joint_ranges[:, 0], self.joint_ranges[:, 1]
        over = np.maximum(self.q - hi, lo - self.q)
        return float(max(0.0, np.nanmax(over))) if len(self.q) else 0.0


def _index(ids: np.ndarray) -> "slice | np.ndarray":
    """``ids`` as a slice when they are consecutive (a view, cheaper to index with), else as they are."""
    ids = np.asarray(ids, int)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


class Tracker:
    """Tracks TCP trajectories in ``scene`` (see module doc).

    Args:
        scene: the compiled scene to run the physics in.
        config: tracker parameters.
    """

    def __init__(self, scene: Scene, config: TrackerConfig | None = None):
        self.scene = scene
        self.config = config or TrackerConfig()
        n_sub = self.config.control_dt / scene.model.opt.timestep
        if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
            raise ValueError("control_dt must be a whole multiple of the physics timestep")
        self.n_sub = int(round(n_sub))
        # A kinematic copy of robot + table for IK, so props never enter the IK problem.
        self.ik_scene = Scene(None, robot=scene.robot.reload(), timestep=scene.model.opt.timestep)
        m = self.ik_scene.model
        self.configuration = mink.Configuration(m)
        idx = self.ik_scene.index
        self._ik_qadr = idx.qpos_adr
        self._ik_dadr = idx.dof_adr
        self.frame_task = mink.FrameTask(
            frame_name=m.site(idx.tcp_site).name, frame_type="site",
            position_cost=self.config.position_cost, orientation_cost=self.config.orientation_cost,
            lm_damping=1e-3,
        )
        self.posture_task = mink.PostureTask(m, cost=self.config.posture_cost)
        spec = scene.robot.spec
        velocities = {f"panda/{j}": v for j, v in zip(spec.arm_joints, spec.velocity_limits)}
        table = m.geom("table").id
        self.limits = [
            mink.ConfigurationLimit(m),
            ConstantVelocityLimit(m, velocities),
            mink.CollisionAvoidanceLimit(
                m, geom_pairs=[([int(g) for g in idx.hand_geoms], [table])],
                minimum_distance_from_collisions=self.config.table_clearance,
                collision_detection_distance=0.05,
            ),
        ]
        self.tasks = [self.frame_task, self.posture_task]
        # mink.solve_ik's step, bit for bit, without its per-call glue (sim.control.ik)
        self._step = IKStep(self.configuration, self.tasks, self.limits, self.config.damping, self.config.solver)
        self._home_q = self.ik_scene.data.qpos.copy()
        self._home_q[self._ik_qadr] = spec.home

    # -- reuse (one tracker per worker process, see sim.jobs.worker) --------------------------
    def reset(self, scene: Scene) -> "Tracker":
        """Track in ``scene`` from now on, keeping the IK model; return ``self``.

        The IK model is the robot and the table only (no props), so one serves every
        scene built from the same robot file with the same timestep: reusing it skips
        parsing and compiling the robot again. Every rollout starts the IK from the home
        pose (:meth:`solve_start`), so a reused tracker gives the same numbers as a new one.

        Raises:
            ValueError: ``scene`` has another robot file or timestep than the IK model.
        """
        if (str(scene.robot.source) != str(self.ik_scene.robot.source)
                or scene.model.opt.timestep != self.ik_scene.model.opt.timestep):
            raise ValueError(f"this tracker's IK model is {self.ik_scene.robot.source} at timestep "
                             f"{self.ik_scene.model.opt.timestep}; the scene has {scene.robot.source} at "
                             f"{scene.model.opt.timestep}: build a new Tracker for it")
        self.scene = scene
        return self

    # -- kinematics ---------------------------------------------------------------------
    def _set_target(self, p: np.ndarray) -> None:
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(_TOOL_DOWN_SO3, p))

    def _ik_step(self, dt: float) -> np.ndarray:
        v = self._step(dt)
        self.configuration.integrate_inplace(v, dt)
        return v

    def _tcp(self) -> np.ndarray:
        return self.configuration.data.site_xpos[self.ik_scene.index.tcp_site].copy()

    def solve_start(self, p0: np.ndarray, at_rest: bool = False) -> tuple[np.ndarray, float]:
        """Joint angles (7,) that put the TCP at ``p0`` pointing down, and the residual (m).

        With ``at_rest`` the IK goes on until its step is below ``config.start_rest_velocity``
        (the orientation and posture settled too), so a plan from there starts at rest.
        """
        self.configuration.update(self._home_q.copy())
        self.posture_task.set_target(self._home_q.copy())
        self._set_target(p0)
        dt = 0.02
        for _ in range(self.config.start_iterations):
            self._ik_step(dt)
            if np.linalg.norm(self._tcp() - p0) < 1e-4:
                break
        if at_rest:
            for _ in range(self.config.start_iterations):
                v = self._ik_step(dt)
                if np.max(np.abs(v[self._ik_dadr])) < self.config.start_rest_velocity:
                    break
        return self.configuration.q[self._ik_qadr].copy(), float(np.linalg.norm(self._tcp() - p0))

    def reach_errors(self, points: np.ndarray) -> np.ndarray:
        """IK residual (m) of each base-frame point (N, 3), tool pointing down, from home.

        A point is reachable when its residual is below ``config.reach_tolerance``; use
        this to reject randomised layouts before simulating them.
        """
        pts = np.asarray(points, float).reshape(-1, 3)
        return np.array([self.solve_start(p)[1] for p in pts])

    def plan(self, trajectory: TimedTrajectory) -> JointPlan:
        """The joint reference for ``trajectory`` (base frame) at the control rate."""
        dt = self.config.control_dt
        q0, start_error = self.solve_start(trajectory.position(0.0), at_rest=True)
        n = int(np.ceil((trajectory.duration + self.config.settle_time) / dt)) + 1
        times = np.arange(n) * dt
        targets = trajectory.position(times)
        q = np.empty((n, 7))
        qd = np.zeros((n, 7))
        tcp = np.empty((n, 3))
        ik_q = np.empty((n, self.configuration.model.nq))
        q[0], tcp[0], ik_q[0] = q0, self._tcp(), self.configuration.q
        for k in range(1, n):
            self._set_target(targets[k])
            v = self._ik_step(dt)
            q[k] = self.configuration.q[self._ik_qadr]
            qd[k] = v[self._ik_dadr]
            tcp[k] = self._tcp()
            ik_q[k] = self.configuration.q
        return JointPlan(times=times, q=q, qd=qd, tcp=tcp, target=targets, start_error=start_error, ik_q=ik_q)

    # -- physics ------------------------------------------------------------------------
    def rollout(self, trajectory: TimedTrajectory, monitor=None,
                on_tick: Callable[[int, float, "Rollout"], None] | None = None,
                plan: JointPlan | None = None) -> Rollout:
        """Track ``trajectory`` (base frame) in the scene's physics.

        Args:
            trajectory: the commanded TCP path.
            monitor: a skill :class:`~sim.skills.base.TaskMonitor` stepped every tick.
            on_tick: called as ``on_tick(k, t, rollout)`` after tick ``k`` (the rollout's
                arrays are filled up to row ``k``), e.g. to render video frames.
            plan: a precomputed :meth:`plan` (computed here when omitted).
        """
        plan = plan if plan is not None else self.plan(trajectory)
        run = _Run(self, plan, trajectory.duration, monitor, on_tick)
        # the servo targets of every physics step, interpolated between ticks: U[k - 1, s] is
        # u(k-1) + (u(k) - u(k-1)) (s + 1) / n_sub, u(k) = q_ref(k) + (kv / kp) qd_ref(k), u(0) = q_ref(0)
        u_next = plan.q[1:] + run.ff * plan.qd[1:]
        u_prev = np.concatenate([plan.q[:1], u_next[:-1]])
        U = u_prev[:, None, :] + (u_next - u_prev)[:, None, :] * run.fractions[None]
        for k in range(1, run.n):
            run.step(k, U[k - 1])
        return run.finish()

    def rollout_online(self, path: SwitchedPath, controller: Callable[[int, float], bool], monitor=None,
                       on_tick: Callable[[int, float, "Rollout"], None] | None = None,
                       plan: JointPlan | None = None) -> Rollout:
        """Track a path that may switch to a new plan mid-rollout (:mod:`sim.control.online`).

        Before tick k's IK step, ``controller(k - 1, t_{k-1})`` sees the world as it is after tick
        k - 1 and may switch ``path`` (returning True). Until the first switch the joint reference is
        the first plan's (``plan``, computed here when omitted); from then on the IK follows the
        path tick by tick, resumed from its own state at the switch (:attr:`JointPlan.ik_q`). The IK
        depends on its configuration only, so a rollout whose path never switches is
        :meth:`rollout`'s, bit for bit, and one that switches is the interleaved IK's.
        """
        first = path.layers[0][1]
        plan = plan if plan is not None else self.plan(first)
        run = _Run(self, plan, path.duration, monitor, on_tick)
        q, qd, tcp, target = plan.q.copy(), plan.qd.copy(), plan.tcp.copy(), plan.target.copy()
        run.rollout.planned, run.rollout.reference_tcp, run.rollout.q_ref, run.rollout.qd_ref = target, tcp, q, qd
        dt, online, u_prev = self.config.control_dt, False, plan.q[0]
        for k in range(1, run.n):
            if controller(k - 1, float(plan.times[k - 1])) and not online:
                online = True
                self.configuration.update(plan.ik_q[k - 1].copy())  # the IK's state after tick k - 1
                self.posture_task.set_target(self._home_q.copy())
            if online:
                target[k] = path.position(float(plan.times[k]))
                self._set_target(target[k])
                v = self._ik_step(dt)
                q[k], qd[k], tcp[k] = self.configuration.q[self._ik_qadr], v[self._ik_dadr], self._tcp()
            u = q[k] + run.ff * qd[k]
            run.step(k, u_prev[None, :] + (u - u_prev)[None, :] * run.fractions)
            u_prev = u
        return run.finish()

    def _prop_joint_ids(self) -> list[int]:
        """Limited slide/hinge joints outside the robot (props' end stops)."""
        m = self.scene.model
        robot_bodies = {int(m.jnt_bodyid[j]) for j in range(m.njnt) if m.joint(j).name.startswith("panda/")}
        return [j for j in range(m.njnt) if m.jnt_limited[j] and int(m.jnt_bodyid[j]) not in robot_bodies
                and not m.joint(j).name.startswith("panda/")
                and int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))]

    def _prop_end_stops(self) -> np.ndarray:
        m = self.scene.model
        ids = self._prop_joint_ids()
        return np.array([[m.jnt_qposadr[j], m.jnt_range[j, 0], m.jnt_range[j, 1]] for j in ids]).reshape(-1, 3)

    def _contact_watches(self) -> ContactWatches:
        m, idx = self.scene.model, self.scene.index
        hand = set(int(g) for g in idx.hand_geoms)
        arm = set(int(g) for g in idx.arm_geoms) - hand
        table = {m.geom("table").id}
        robot_geoms = set(int(g) for g in idx.arm_geoms)
        world = {m.geom("table").id, m.geom("floor").id}
        props = {g for g in range(m.ngeom) if g not in robot_geoms and g not in world
                 and (m.geom_contype[g] or m.geom_conaffinity[g])}
        return ContactWatches(m.ngeom, [ContactWatch("hand_table", hand, table), ContactWatch("arm_table", arm, table),
                                         ContactWatch("hand_props", hand, props), ContactWatch("arm_props", arm, props)])


class _Run:
    """One rollout's physics and bookkeeping, shared by :meth:`Tracker.rollout` and
    :meth:`Tracker.rollout_online`: the scene reset to the plan's start, then :meth:`step` per tick
    (the servo targets of its physics steps given), then :meth:`finish`."""

    def __init__(self, tracker: Tracker, plan: JointPlan, duration: float, monitor, on_tick) -> None:
        self.tracker, self.monitor, self.on_tick = tracker, monitor, on_tick
        scene = self.scene = tracker.scene
        m, d, idx = scene.model, scene.data, scene.index
        self.m, self.d = m, d
        scene.reset()
        scene.set_arm(plan.q[0])
        n = self.n = len(plan.times)
        self.times = plan.times
        self.ff = idx.kv / np.where(idx.kp > 0, idx.kp, 1.0)
        rollout = self.rollout = Rollout(
            times=plan.times, planned=plan.target, achieved=np.full((n, 3), np.nan),
            reference_tcp=plan.tcp, q=np.full((n, 7), np.nan), q_ref=plan.q,
            duration=duration, start_error=plan.start_error, joint_ranges=idx.joint_ranges,
            qd=np.zeros((n, 7)), velocity_limits=np.asarray(scene.robot.spec.velocity_limits, float),
            qd_ref=plan.qd,
        )
        self.stops = tracker._prop_end_stops()
        self.stop_max = np.zeros(len(self.stops))
        self.watches = tracker._contact_watches()
        self.forces = np.zeros((n, len(self.watches.watches)))
        self.forces[0] = self.watches.peaks(m, d)  # the start state: shown in the trace, not counted in the summary
        rollout.contact_force = {w.name: self.forces[:, i] for i, w in enumerate(self.watches.watches)}
        rollout.achieved[0] = d.site_xpos[idx.tcp_site]
        rollout.q[0] = d.qpos[idx.qpos_adr]
        if monitor is not None:
            monitor.step(0.0)
        if on_tick is not None:
            on_tick(0, 0.0, rollout)
        self.fractions = (np.arange(1, tracker.n_sub + 1) / tracker.n_sub)[:, None]  # s / n_sub, s = 1 .. n_sub
        # views into the data, fetched once (MuJoCo never moves them); slices where the ids are a range
        self.ctrl, self.qpos, self.qvel, self.site_xpos = d.ctrl, d.qpos, d.qvel, d.site_xpos
        self.ctrl_at, self.qpos_at = _index(idx.actuator_ids), _index(idx.qpos_adr)
        self.dof_at = _index(idx.dof_adr)
        self.bad_qacc = d.warning[mujoco.mjtWarning.mjWARN_BADQACC]
        self.tcp = idx.tcp_site

    def step(self, k: int, servo_targets: np.ndarray) -> None:
        """Tick ``k``: the physics steps with these servo targets (n_sub, 7), then the records."""
        m, d, rollout, ctrl, ctrl_at = self.m, self.d, self.rollout, self.ctrl, self.ctrl_at
        for u in servo_targets:
            ctrl[ctrl_at] = u
            mujoco.mj_step(m, d)
        t = float(self.times[k])
        if not np.isfinite(self.qpos).all() or self.bad_qacc.number > 0:
            rollout.unstable = True
        rollout.achieved[k] = self.site_xpos[self.tcp]
        rollout.q[k] = self.qpos[self.qpos_at]
        rollout.qd[k] = self.qvel[self.dof_at]
        stops = self.stops
        if len(stops):
            qs = d.qpos[stops[:, 0].astype(int)]
            self.stop_max = np.maximum(self.stop_max, np.maximum(qs - stops[:, 2], stops[:, 1] - qs))
        self.forces[k] = self.watches.update(m, d, t)
        if self.monitor is not None:
            self.monitor.step(t)
        if self.on_tick is not None:
            self.on_tick(k, t, rollout)

    def finish(self) -> Rollout:
        m, d, rollout = self.m, self.d, self.rollout
        rollout.warnings = {_WARNINGS[i]: int(d.warning[i].number) for i in _WARNINGS if d.warning[i].number > 0}
        rollout.contacts = {w.name: w.summary(self.tracker.config.control_dt) for w in self.watches.watches}
        names = [m.joint(int(j)).name for j in self.tracker._prop_joint_ids()]
        rollout.prop_end_stops = {nm: round(max(0.0, float(v)), 6) for nm, v in zip(names, self.stop_max)}
        checker = self.scene.robot.self_collision
        if checker is not None:  # the arm never collides with itself in the scene: looked for on its own model
            rollout.self_collision = checker.over(rollout.times, rollout.q)
        return rollout

"""sim: validate Cartesian reproductions on a Franka Panda in headless MuJoCo.

The pieces, each usable on its own:

* :func:`sim.track` — one call: lay out a skill's scene, track a ``(T, 3)`` trajectory
  with the Panda, check via points and the task, optionally render a video;
* :mod:`sim.skills` — the skills (``picking``, ``pressing``, ``pushing``): their task
  frames and scene layouts (:class:`~sim.skills.PickingLayout`, ...), which can be built
  from explicit prop positions or inferred from a trajectory;
* :class:`sim.scene.Scene` — the MuJoCo scene (table, lights, cameras, robot, props);
* :class:`sim.tracker.Tracker` — mink differential IK + position servos + physics;
* :class:`sim.render.VideoRenderer` — offscreen rendering with path overlays to MP4.

Scenes from explicit prop positions (what a demonstrator that randomises scenes needs)::

    from sim.skills import PickingLayout
    layout = PickingLayout(start=(0.45, -0.2, 0.35),
                           magnets=((0.70, -0.05, 0.16), (0.60, 0.08, 0.08)),
                           place=(0.60, 0.22, 0.17))
    layout.targets()            # {"start", "goal", "via"} in the skill frame
    layout.targets_in_base()    # the same in the Panda base frame
    X, via = layout.scripted_path(100)        # a simple path that does the task
    result = sim.track(X, layout=layout, via_nodes=via)

Importing :mod:`sim` sets ``MUJOCO_GL=egl`` unless the user already chose a backend,
because rendering is headless.
"""

from __future__ import annotations

from sim.gl import USER_GL  # noqa: F401 - sets MUJOCO_GL=egl unless the user chose a backend

__all__ = ["TrackResult", "track"]


def __getattr__(name: str):
    # Lazy: ``import sim.exceptions`` (or the CLI's argument checks) should not pay for
    # importing MuJoCo, dm_control and mink.
    if name in __all__:
        from sim import api

        return getattr(api, name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")

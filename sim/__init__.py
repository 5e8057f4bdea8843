"""sim: validate Cartesian reproductions on a Franka Panda in headless MuJoCo.

The package is split into rooms, each a folder; imports run downhill only, in this order:

==================  ================================================================
room                what it is about
==================  ================================================================
``sim.robot``       finding and preparing an arm model: adapters, MJCF surgery, Franka's limits
``sim.scene``       the MuJoCo world: arena (table, lights, cameras), robot, props, the scene cache
``sim.control``     timing a path, differential IK (mink), servos, physics stepping, contacts
``sim.skills``      what a task is: layouts, props, monitors, and the variations of new scenes
``sim.verdict``     the checks (a registry), their limits, one rollout's report
``sim.report``      what a person looks at: report.html, figures, traces, videos
``sim.api``         the one-call API: :func:`sim.track`, :class:`sim.RolloutSettings`, :class:`sim.Video`
``sim.jobs``        the jobs a user starts and their settings: run, benchmark, demonstrate
``sim.commands``    the command line, one module a command
==================  ================================================================

``sim.exceptions`` holds every exception type (one tree with :mod:`mccb.exceptions`); ``sim.gl``
picks the headless OpenGL backend before MuJoCo loads.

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
from sim.moved import install as _install_moved

_install_moved()  # earlier releases' module paths (sim.limits, sim.tracker, ...), deprecated

#: The public names of the top level, by the module that holds them (imported when first used).
_LAZY = {"track": "sim.api", "TrackResult": "sim.api", "Simulator": "sim.api", "RolloutSettings": "sim.api",
         "Video": "sim.api", "Limits": "sim.verdict.limits", "plan_scenes": "sim.jobs.planning",
         "load_demonstrations": "sim.jobs.demonstrations"}

__all__ = list(_LAZY)


def __getattr__(name: str):
    # Lazy: ``import sim.exceptions`` (or the CLI's argument checks) should not pay for
    # importing MuJoCo, dm_control and mink.
    if name in _LAZY:
        import importlib  # deferred: only when a public name is first used

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")

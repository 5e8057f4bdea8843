"""Which OpenGL backend MuJoCo renders with: ``MUJOCO_GL``, headless EGL unless the user chose.

Imported first by :mod:`sim` (before MuJoCo or dm_control can read the variable), so
:data:`USER_GL` is what the user asked for and ``MUJOCO_GL`` defaults to ``egl``.
"""

from __future__ import annotations

import os

__all__ = ["USER_GL"]

#: The backend the user asked for (``MUJOCO_GL`` before sim was imported), or None.
USER_GL: str | None = os.environ.get("MUJOCO_GL") or None
os.environ.setdefault("MUJOCO_GL", "egl")

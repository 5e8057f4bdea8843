"""Task frames: where a skill's own coordinates sit in the Panda base frame.

A task frame ``F`` is a rigid transform from skill coordinates to the Panda base frame
``B`` (the world frame of every scene: origin at the centre of the arm's mounting flange,
``z`` up, ``x`` pointing away from the arm's cable side, i.e. forward). Task frames are
rotations about the vertical axis plus a translation,

.. math::

    p_B = R_z(\\theta)\\, p_F + t, \\qquad R_z(\\theta) = \\begin{bmatrix}
    \\cos\\theta & -\\sin\\theta & 0 \\\\ \\sin\\theta & \\cos\\theta & 0 \\\\ 0 & 0 & 1
    \\end{bmatrix},

so "up" is the same in both frames and table heights carry over.

Example::

    >>> import numpy as np
    >>> frame = TaskFrame(yaw=np.pi / 2, origin=(0.4, 0.0, 0.1))
    >>> frame.to_base([[1.0, 0.0, 0.0]]).round(3).tolist()
    [[0.4, 1.0, 0.1]]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

__all__ = ["TaskFrame"]


@dataclass(frozen=True)
class TaskFrame:
    """A skill frame in the Panda base frame: yaw ``theta`` (rad) about ``z`` and origin ``t`` (m)."""

    yaw: float = 0.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    description: str = field(default="", compare=False)

    @property
    def rotation(self) -> np.ndarray:
        """The 3x3 rotation ``R_z(theta)`` from skill to base coordinates."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    @property
    def translation(self) -> np.ndarray:
        """The origin of the skill frame in the base frame, shape (3,)."""
        return np.asarray(self.origin, dtype=float)

    def to_base(self, points: npt.ArrayLike) -> np.ndarray:
        """Map points (..., 3) from skill to base coordinates."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + self.translation

    def from_base(self, points: npt.ArrayLike) -> np.ndarray:
        """Map points (..., 3) from base to skill coordinates."""
        p = np.asarray(points, dtype=float)
        return (p - self.translation) @ self.rotation

    def direction_to_base(self, vectors: npt.ArrayLike) -> np.ndarray:
        """Rotate free vectors (..., 3) from skill to base coordinates."""
        return np.asarray(vectors, dtype=float) @ self.rotation.T

    @property
    def quat(self) -> np.ndarray:
        """The rotation as a MuJoCo quaternion ``(w, x, y, z)``."""
        return np.array([np.cos(self.yaw / 2), 0.0, 0.0, np.sin(self.yaw / 2)])

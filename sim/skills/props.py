"""Props: scene objects that own their MJCF, attached by the scene.

The seam is dm_control's composer ``Entity`` (``dm_control/composer/entity.py``): a prop
builds its own :class:`dm_control.mjcf.RootElement` in :meth:`Prop._build`, keeps handles
to the elements it made (bodies, joints, geoms), and is *attached* to a scene's MJCF,
which prefixes its names with ``"<name>/"``. Code that reads a prop's state in a compiled
scene goes through those handles, ``scene.physics.bind(prop.joint).qpos``, never through
name strings.

This is a light equivalent of ``composer.Entity`` rather than the class itself: the
scenes here are plain MJCF roots stepped with :mod:`mujoco` directly (no composer
``Arena``, ``Task`` or observables), and composer's entity carries an observables and
episode-hook machinery that nothing here would use. The shape is the same: ``_build``,
``mjcf_model``, ``attach_to`` (composer's ``Entity.attach`` / ``Arena.add_free_entity``).

A *free* prop (a magnet that the hand can carry) gets its free joint on the attachment
frame, as composer's ``add_free_entity`` does, since MuJoCo only allows free joints at
the top level.
"""

from __future__ import annotations

import abc
from typing import Any, Sequence

from dm_control import mjcf

__all__ = ["Prop"]


class Prop(abc.ABC):
    """A scene object that builds and owns its MJCF (see the module doc).

    Args:
        name: the prop's model name; its elements are prefixed ``"<name>/"`` in a scene.
        pos, quat: where a *free* prop's frame sits in the scene (base frame, m; wxyz).
        free: give the prop a free joint (on its attachment frame) when attached.
        **kwargs: passed to :meth:`_build`.

    Attributes:
        frame: the attachment frame in the scene's MJCF once attached (a free prop's body).
    """

    def __init__(self, name: str, *, pos: Sequence[float] | None = None, quat: Sequence[float] | None = None,
                 free: bool = False, **kwargs: Any):
        self.name = name
        self.free = free
        self._pos, self._quat = pos, quat
        self._mjcf_root = mjcf.RootElement(model=name)
        self.frame: mjcf.Element | None = None
        self._build(**kwargs)

    @abc.abstractmethod
    def _build(self, **kwargs: Any) -> None:
        """Add this prop's bodies, joints and geoms to :attr:`mjcf_model` and keep handles."""

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        """The prop's own MJCF root."""
        return self._mjcf_root

    def attach_to(self, arena: mjcf.RootElement) -> mjcf.Element:
        """Attach this prop to ``arena`` (once); return its attachment frame."""
        if self.frame is not None:
            raise RuntimeError(f"prop {self.name!r} is already attached")
        frame = arena.attach(self.mjcf_model)
        if self._pos is not None:
            frame.pos = list(self._pos)
        if self._quat is not None:
            frame.quat = list(self._quat)
        if self.free:
            frame.add("freejoint", name=f"{self.name}_free")
        self.frame = frame
        return frame

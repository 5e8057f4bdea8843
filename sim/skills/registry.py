"""The one table of skills: name -> skill class.

A skill is one :class:`~sim.skills.base.SkillLayout` subclass; :func:`register` adds it
(the built-in ones are registered in :mod:`sim.skills`). Everything else — new scenes,
the demonstrator, loading demonstrations, tracking, and the command line's choices,
defaults and help — reads this table::

    >>> from sim.skills import registry
    >>> registry.names()
    ('picking', 'pressing', 'pushing')
    >>> registry.get("pressing").n_via
    1

A new skill "wiping" is ``sim/skills/wiping.py`` holding ``class WipingLayout(SkillLayout)``
and one call, ``registry.register(WipingLayout)``.
"""

from __future__ import annotations

import inspect
from typing import TypeVar

from sim.exceptions import SimInputError, UnknownSkillError
from sim.skills.base import SkillLayout

__all__ = ["SKILLS", "register", "unregister", "get", "names", "descriptions", "default_via_nodes"]

#: Skill name -> skill class, in registration order. Read it through the functions below.
SKILLS: dict[str, type[SkillLayout]] = {}

S = TypeVar("S", bound=type[SkillLayout])


def register(cls: S, *, replace: bool = False) -> S:
    """Add the skill class ``cls`` under ``cls.skill``; returns ``cls`` (usable as a decorator).

    Raises:
        SimInputError (a ``ValueError``): ``cls`` is not a concrete
            :class:`SkillLayout` subclass (the message names the missing methods),
            ``cls.skill`` is not a non-empty name without commas, or the name is taken by
            another class and ``replace`` is false.
    """
    if not (isinstance(cls, type) and issubclass(cls, SkillLayout)):
        raise SimInputError(f"a skill must be a SkillLayout subclass, got {cls!r}")
    if inspect.isabstract(cls):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise SimInputError(f"skill class {cls.__name__} does not define {missing}")
    name = getattr(cls, "skill", None)
    if not isinstance(name, str) or not name or "," in name:
        raise SimInputError(f"{cls!r} needs a class attribute skill: a non-empty name without commas")
    if name in SKILLS and SKILLS[name] is not cls and not replace:
        raise SimInputError(f"a skill named {name!r} is already registered ({SKILLS[name].__name__}); "
                                "pick another name or pass replace=True")
    SKILLS[name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove the skill ``name`` (e.g. a test's toy skill); :class:`UnknownSkillError` if absent."""
    get(name)
    del SKILLS[name]


def get(name: str) -> type[SkillLayout]:
    """The class of skill ``name``, or :class:`UnknownSkillError` listing the registered skills."""
    try:
        return SKILLS[name]
    except (KeyError, TypeError):
        raise UnknownSkillError(f"unknown skill {name!r}; choose from {', '.join(SKILLS)}") from None


def names() -> tuple[str, ...]:
    """The registered skill names, in registration order."""
    return tuple(SKILLS)


def descriptions() -> dict[str, str]:
    """Skill name -> its one-line description (for help texts)."""
    return {name: cls.description for name, cls in SKILLS.items()}


def default_via_nodes(name: str) -> list[int] | None:
    """The via nodes demonstrations of ``name`` get when their file names none, if fixed;
    ``None`` when they are found in the demonstrations' mean path."""
    fixed = get(name).fixed_via_nodes
    return None if fixed is None else list(fixed)

"""Locate the MJCF assets shipped with :mod:`sim`.

The models live in the repository's top-level ``assets/`` folder, which the wheel
installs as the package ``sim.assets`` (see ``pyproject.toml``). :func:`asset_path`
finds a file through :func:`importlib.resources.files` when ``sim`` is installed, and
falls back to ``<repo>/assets`` when ``sim`` is imported from a source checkout (where
``sim.assets`` is not importable because ``assets/`` is not inside ``sim/``).

Example::

    >>> from sim.robot.assets import asset_path
    >>> asset_path("panda.xml").name
    'panda.xml'
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from sim.exceptions import SimError

__all__ = ["asset_path", "robot_label"]

#: The repository's assets folder, used when ``sim`` runs from a source checkout.
_SOURCE_ASSETS = Path(__file__).resolve().parents[2] / "assets"


def _installed(name: str) -> Path | None:
    try:
        candidate = importlib.resources.files("sim.assets").joinpath(name)
    except (ModuleNotFoundError, TypeError):
        return None
    if candidate.is_file():
        return Path(str(candidate))
    return None


def asset_path(name: str) -> Path:
    """Return the path of the shipped asset ``name`` (e.g. ``"panda.xml"``).

    Raises:
        SimError: the asset does not exist in the installed package nor in the checkout.
    """
    found = _installed(name)
    if found is not None:
        return found
    source = _SOURCE_ASSETS / name
    if source.is_file():
        return source
    raise SimError(
        f"cannot find the sim asset {name!r}: neither the installed package 'sim.assets' "
        f"nor {_SOURCE_ASSETS} holds it; reinstall mccb"
    )


def robot_label(source: object) -> str:
    """A robot model's name for a person: ``embedded Panda`` for the shipped model, else the file's name.

    >>> robot_label(asset_path("panda.xml")), robot_label("/models/franka_fr3/fr3.xml")
    ('embedded Panda', 'fr3.xml')
    """
    try:
        if Path(str(source)).resolve() == asset_path("panda.xml").resolve():
            return "embedded Panda"
    except (OSError, SimError):  # a label only: an unreadable path still has a name
        pass
    return Path(str(source)).name

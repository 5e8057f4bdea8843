"""What a result was computed with: mccb's version and commit, Python, and the named distributions' versions.

A result file that says which code made it can be compared with another one honestly: two
success rates from different MuJoCo versions are a measurement of MuJoCo as much as of the
skill. :func:`environment` returns that part of a result's provenance as a JSON-ready dict:

==============  ==============================================================================
key             meaning
==============  ==============================================================================
``mccb``        the installed distribution's version (:data:`mccb.__version__`)
``git``         ``{"commit", "dirty"}`` when the ``mccb`` package runs from a git checkout (the
                folder holding it is the work tree's top): the commit checked out and whether
                tracked files differ from it; ``null`` otherwise (an installed wheel, an
                exported source tree)
``python``      the interpreter's version (``3.11.7``)
``platform``    the operating system and machine (``Linux-x86_64``)
``packages``    each distribution asked for by name -> its installed version, or ``null``
                when it is not installed
==============  ==============================================================================

The core names only its own dependencies; a caller passes the names of the libraries its
results depend on (the simulator passes its physics and IK libraries' names). The data a
result was computed from is named by :func:`file_fingerprint`: a file's name and SHA-256.

>>> env = environment(["numpy", "no-such-distribution"])
>>> sorted(env), env["packages"]["no-such-distribution"] is None
(['git', 'mccb', 'packages', 'platform', 'python'], True)
"""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable

import mccb

__all__ = ["environment", "git_state", "distribution_versions", "file_fingerprint", "sha256_of", "CORE_DISTRIBUTIONS",
           "PACKAGE_ROOT"]

#: The core's numerical dependencies, whose versions every core result records.
CORE_DISTRIBUTIONS = ("numpy", "scipy", "scikit-learn", "cvxpy")
#: The folder holding the ``mccb`` package: a git work tree's top when mccb runs from a checkout.
PACKAGE_ROOT = Path(__file__).resolve().parents[1]
#: Seconds a git query may take before the commit is recorded as unknown.
_GIT_TIMEOUT_S = 10.0


def _git(root: Path, *args: str) -> str | None:
    # GIT_DIR and friends would point git at another repository than the one mccb lies in
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, env=env,
                             timeout=_GIT_TIMEOUT_S, check=False)
    except (OSError, subprocess.SubprocessError):  # no git installed, or it hung
        return None
    return out.stdout if out.returncode == 0 else None


@functools.lru_cache(maxsize=8)
def git_state(root: Path = PACKAGE_ROOT) -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` of the git work tree whose top is ``root``, else ``None``.

    ``root`` must be the work tree's top itself: a package installed into a virtual
    environment that happens to lie inside some other repository is not that repository's
    commit. ``dirty`` counts tracked files only (untracked results lying in the tree do not
    change the code). Asked once per process and root.
    """
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or Path(top.strip()).resolve() != Path(root).resolve():
        return None
    commit = _git(root, "rev-parse", "HEAD")
    if commit is None:  # a repository without a commit yet
        return None
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    return {"commit": commit.strip(), "dirty": None if status is None else bool(status.strip())}


def distribution_versions(names: Iterable[str]) -> dict[str, str | None]:
    """Each installed distribution's version by name (``None`` when it is not installed), in the order given."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def sha256_of(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_fingerprint(path: str | os.PathLike) -> dict[str, str]:
    """``{"name", "sha256"}`` of a data file (its name only: the same file elsewhere is the same data)."""
    return {"name": Path(path).name, "sha256": sha256_of(path)}


def environment(distributions: Iterable[str] = CORE_DISTRIBUTIONS) -> dict[str, Any]:
    """The environment part of a result's provenance (see the module doc for the keys)."""
    return {"mccb": mccb.__version__, "git": git_state(), "python": platform.python_version(),
            "platform": f"{platform.system()}-{platform.machine()}",
            "packages": distribution_versions(distributions)}

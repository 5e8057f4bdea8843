"""A job's settings as one object each: what ``mccb run`` and ``mccb benchmark sim`` do.

A job is described by a frozen dataclass, checked when it is made, and handed down as it is:
:class:`RunConfig` (learn one skill, validate it in K new scenes) and :class:`BenchmarkConfig`
(every method on every skill in the same K scenes). Inside them, the parts that mean the same
in every job travel as their own objects: where the scenes lie
(:class:`~sim.skills.variations.Placement`), how each rollout runs and is filmed
(:class:`~sim.api.RolloutSettings`: robot, limits, tracker, camera, video format) and where the
tasks run (:class:`mccb.parallel.ExecutorSpec`: a local pool or Ray, its workers, its address).

>>> RunConfig("pressing", n_scenes=3).filmed
(0,)
>>> RunConfig("pressing", n_scenes=3, video="all").filmed
(0, 1, 2)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mccb.methods import METHODS
from mccb.parallel import ExecutorSpec
from mccb.validation import check_positive_int
from sim.api import RolloutSettings
from sim.exceptions import SimInputError
from sim.skills import SKILLS, layout_class
from sim.skills.variations import DEFAULT_PLACEMENT, Placement

__all__ = ["RunConfig", "BenchmarkConfig", "VIDEO_CHOICES", "SOURCES"]

#: Which scenes of a run are filmed.
VIDEO_CHOICES = ("first", "all", "none")
#: Where a benchmark's demonstrations come from.
SOURCES = ("embedded", "rail")


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SimInputError(f"the seed must be a whole number >= 0, got {seed!r}")


@dataclass(frozen=True)
class RunConfig:
    """``mccb run``: learn ``skill`` from demonstrations and validate it in ``n_scenes`` new scenes.

    Attributes:
        skill: a registered skill (``picking``, ``pressing``, ``pushing``, ...).
        demos: a demonstrations file (RAIL ``.mat`` or ``.npz``); ``None``: the embedded ones.
        n_scenes: new scenes K (>= 1), scene k of :attr:`seed` (:func:`sim.jobs.planning.plan_scene`).
        seed: seed of the new scenes.
        out: output folder (default ``runs/<skill>``).
        video: which scenes to film: ``"first"``, ``"all"`` or ``"none"``.
        force: replace an earlier run in ``out`` (only its own files).
        placement: how far the new scenes' props and start move.
        rollout: robot, limits, tracker, camera and video format of every rollout.
        executor: where the scenes are tracked (the report does not depend on it).
    """

    skill: str
    demos: str | Path | None = None
    n_scenes: int = 10
    seed: int = 0
    out: str | Path | None = None
    video: str = "first"
    force: bool = False
    placement: Placement = DEFAULT_PLACEMENT
    rollout: RolloutSettings = field(default_factory=RolloutSettings)
    executor: ExecutorSpec = field(default_factory=ExecutorSpec)

    def __post_init__(self) -> None:
        layout_class(self.skill)  # an unknown skill names the registered ones
        if self.video not in VIDEO_CHOICES:
            raise SimInputError(f"video must be 'first', 'all' or 'none', got {self.video!r}")
        check_positive_int(self.n_scenes, "the number of scenes", error=SimInputError)
        _check_seed(self.seed)
        for name, kind in (("placement", Placement), ("rollout", RolloutSettings), ("executor", ExecutorSpec)):
            if not isinstance(getattr(self, name), kind):
                raise SimInputError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")

    @property
    def out_dir(self) -> Path:
        """The output folder."""
        return Path(self.out) if self.out is not None else Path("runs") / self.skill

    @property
    def filmed(self) -> tuple[int, ...]:
        """The scenes filmed."""
        return tuple(k for k in range(self.n_scenes) if self.video == "all" or (self.video == "first" and k == 0))


@dataclass(frozen=True)
class BenchmarkConfig:
    """``mccb benchmark sim``: every method on every skill, in the same ``n_scenes`` new scenes.

    Attributes:
        skills, methods: the skills and methods (:data:`mccb.methods.METHODS`) of the table.
        n_scenes, seed: scenes 0 .. K-1 of the seed, the same for every method.
        source: ``"embedded"`` demonstrations or the ``"rail"`` recordings (read from ``rail_dir``,
            ``MCCB_RAIL_DIR`` or ``../shared/data/rail``).
        placement, rollout, executor: as in :class:`RunConfig`.
    """

    skills: tuple[str, ...] = field(default_factory=lambda: tuple(SKILLS))
    methods: tuple[str, ...] = field(default_factory=lambda: tuple(METHODS))
    n_scenes: int = 10
    seed: int = 0
    source: str = "embedded"
    rail_dir: str | None = None
    placement: Placement = DEFAULT_PLACEMENT
    rollout: RolloutSettings = field(default_factory=RolloutSettings)
    executor: ExecutorSpec = field(default_factory=ExecutorSpec)

    def __post_init__(self) -> None:
        object.__setattr__(self, "skills", tuple(self.skills))
        object.__setattr__(self, "methods", tuple(self.methods))
        if not self.skills or not self.methods:
            raise SimInputError("give at least one skill and one method")
        for s in self.skills:
            if s not in SKILLS:
                raise SimInputError(f"unknown skill {s!r}; choose from {', '.join(SKILLS)}")
        for m in self.methods:
            if m not in METHODS:
                raise SimInputError(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
        if self.source not in SOURCES:
            raise SimInputError(f"source must be 'embedded' or 'rail', got {self.source!r}")
        check_positive_int(self.n_scenes, "the number of scenes", error=SimInputError)
        _check_seed(self.seed)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The (skill, method) cells, by skill, then method, as given."""
        return [(s, m) for s in self.skills for m in self.methods]

    def scenes(self) -> int:
        """Scenes tracked in all (cells x scenes)."""
        return len(self.skills) * len(self.methods) * self.n_scenes


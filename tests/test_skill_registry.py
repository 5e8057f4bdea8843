"""A skill is one file plus one registry call: a toy skill added at test time runs the whole job.

The toy skill ("touching": come down onto a touch pad, then move on to a goal point) is
written to a temporary module, imported, registered with one call, and taken through
randomised scenes, the demonstrator, learning and tracking (``sim.jobs.run.run_skill``,
the ``mccb run`` job) with small settings.
"""

from __future__ import annotations

import ast
import importlib.util
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sim.exceptions import SimInputError as InvalidInputError, UnknownSkillError
from sim.skills import registry

TOY_SKILL = textwrap.dedent('''
    """Touching: come down onto a touch pad, then move on to a goal point (a toy skill)."""

    from __future__ import annotations

    from dataclasses import dataclass, replace
    from typing import ClassVar

    import numpy as np

    from sim.exceptions import InvalidLayoutError
    from sim.scene.frames import TaskFrame
    from sim.skills.base import SkillLayout, TaskMonitor, Vec3, check_via_nodes, vec3
    from sim.skills.props import Prop
    from sim.control.trajectory import validate_trajectory

    TOUCH_TOLERANCE = 0.01


    class Pad(Prop):
        """A touch pad on a post; ``site`` marks the middle of its top face."""

        def _build(self, top):
            x, y, z = top
            self.post = self.mjcf_model.worldbody.add(
                "geom", name="post", type="box", size=[0.025, 0.025, z / 2], pos=[x, y, z / 2],
                rgba=[0.7, 0.7, 0.7, 1.0], contype=1, conaffinity=3)
            self.site = self.mjcf_model.worldbody.add("site", name="top", pos=[x, y, z], size=[0.005])


    class TouchMonitor(TaskMonitor):
        def __init__(self, scene, pad):
            self.scene = scene
            self.top = scene.physics.bind(pad.site)
            self.closest = np.inf

        def step(self, t):
            tcp = self.scene.data.site_xpos[self.scene.index.tcp_site]
            self.closest = min(self.closest, float(np.linalg.norm(tcp - self.top.xpos)))

        def result(self):
            ok = self.closest <= TOUCH_TOLERANCE
            return ok, {"closest_m": round(self.closest, 5), "touched": bool(ok)}


    @dataclass(frozen=True)
    class TouchingLayout(SkillLayout):
        skill: ClassVar[str] = "touching"
        description: ClassVar[str] = "touch a pad, then move on to a goal point"
        frame: ClassVar[TaskFrame] = TaskFrame(0.0, (0.0, 0.0, 0.0), "Panda base frame")
        n_via: ClassVar[int] = 1
        contact_phases: ClassVar[tuple] = (0.5,)
        demo_duration: ClassVar[float] = 3.0

        start: Vec3 = (0.45, -0.15, 0.30)
        pad: Vec3 = (0.60, 0.0, 0.10)
        place: Vec3 = (0.50, 0.15, 0.25)

        def __post_init__(self):
            for name in ("start", "pad", "place"):
                object.__setattr__(self, name, vec3(getattr(self, name), name))
            if not 0.03 <= self.pad[2] <= 0.4:
                raise InvalidLayoutError(f"the pad top is {self.pad[2]:.3f} m high, need 0.03-0.4 m")

        @property
        def goal(self):
            return np.asarray(self.place, float)

        def via_points(self):
            return np.asarray([self.pad], float)

        def keypoints(self):
            up = np.array([0.0, 0.0, 0.06])
            pad = np.asarray(self.pad)
            return np.array([self.start, pad + up, pad, pad + up, self.place]), [2]

        @classmethod
        def from_trajectory(cls, X, via_nodes=None):
            X = validate_trajectory(X)
            (node,) = check_via_nodes(via_nodes, len(X), expected=1)
            return cls(start=tuple(X[0]), pad=tuple(X[node]), place=tuple(X[-1]))

        def props(self):
            return [Pad("pad", top=self.pad)]

        def randomized(self, start, offsets):
            return replace(self, start=tuple(start), pad=tuple(np.asarray(self.pad) + offsets(1)[0]))

        def monitor(self, scene):
            (pad,) = scene.props
            return TouchMonitor(scene, pad)
''')


@pytest.fixture
def toy_skill(tmp_path):
    """The toy skill's module, imported from a temporary file and registered (one call)."""
    path = tmp_path / "toy_touching.py"
    path.write_text(TOY_SKILL)
    spec = importlib.util.spec_from_file_location("toy_touching", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["toy_touching"] = module
    spec.loader.exec_module(module)
    registry.register(module.TouchingLayout)  # the one registry line
    try:
        yield module.TouchingLayout
    finally:
        registry.unregister("touching")
        del sys.modules["toy_touching"]


def test_a_toy_skill_runs_through_scenes_demonstrator_learning_and_tracking(toy_skill, tmp_path):
    from sim.jobs.demonstrator import Demonstrator
    from sim.jobs.config import RunConfig
    from sim.jobs.run import run_skill
    from sim.skills.variations import random_layouts

    assert "touching" in registry.names()
    assert registry.descriptions()["touching"] == "touch a pad, then move on to a goal point"

    nominal = toy_skill()
    scenes = random_layouts(nominal, 3, seed=1)
    pads = np.array([s.pad for s in scenes])
    assert np.all(np.abs(pads[:, :2] - nominal.pad[:2]) <= 0.05 + 1e-12)  # moved within the range...
    assert np.all(pads[:, 2] == nominal.pad[2])  # ...in x and y only
    assert len({tuple(p) for p in pads}) == 3

    demos = Demonstrator("touching", n_demos=3, n_samples=200, seed=0).demonstrate()
    assert demos.via_nodes == [50]  # phase 0.5 of 100 nodes
    mat = demos.save_mat(tmp_path / "touching_demos.mat")

    result = run_skill(RunConfig("touching", demos=mat, n_scenes=2, seed=0, out=tmp_path / "run", video="none"))
    report = result.report
    assert report["skill"] == "touching" and report["demonstrations"]["via_nodes"] == [50]
    assert (tmp_path / "run" / "report.json").is_file() and (tmp_path / "run" / "skill.npz").is_file()
    for scene in report["scenes"]:
        rep = scene["report"]
        assert rep["task"]["touched"] and rep["all_via_points_hit"], rep["task"]
    assert report["success_rate"] == 1.0

    # the same path with the pad 4 cm lower than where the tool comes down: not touched
    scene = scenes[0]
    X, via = scene.scripted_path(60)
    import sim

    missed = sim.track(X, layout=toy_skill(start=scene.start, pad=np.add(scene.pad, [0, 0, -0.04]),
                                           place=scene.place), via_nodes=via, duration=3.0)
    assert missed.report["task"]["touched"] is False and missed.success is False


def test_a_skill_without_a_via_node_rule_says_so_instead_of_borrowing_another(toy_skill):
    from sim.jobs.demonstrations import infer_via_nodes

    D = np.zeros((2, 100, 3))
    with pytest.raises(InvalidInputError, match="touching cannot find its 1 via node"):
        infer_via_nodes("touching", D)


def test_registry_refuses_unknown_and_clashing_names(toy_skill):
    with pytest.raises(UnknownSkillError, match="choose from picking, pressing, pushing, touching"):
        registry.get("juggling")
    with pytest.raises(InvalidInputError, match="already registered"):
        registry.register(type("Other", (toy_skill,), {}))
    with pytest.raises(InvalidInputError, match="Half does not define from_trajectory, goal, keypoints, monitor, props"):
        registry.register(type("Half", (toy_skill.__mro__[1],), {"skill": "half"}))
    with pytest.raises(InvalidInputError, match="SkillLayout subclass"):
        registry.register(object)
    assert registry.default_via_nodes("picking") == [31, 64]  # the paper's picking nodes
    assert registry.default_via_nodes("pressing") is None and registry.default_via_nodes("pushing") is None


def _imports(tree: ast.AST) -> set[str]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def _code_strings(tree: ast.AST) -> set[str]:
    """String constants of the code, docstrings left out."""
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef)) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and id(n) not in docs}


def test_generic_sim_code_does_not_name_skills_and_the_scene_does_not_import_them():
    root = Path(__file__).resolve().parents[1] / "sim"
    generic = ["skills/variations.py", "api.py", *(p.relative_to(root).as_posix() for p in sorted(root.glob("jobs/*.py"))),
               *(p.relative_to(root).as_posix() for p in sorted(root.glob("scene/*.py")))]
    trees = {name: ast.parse((root / name).read_text()) for name in generic}
    assert {"jobs/demonstrator.py", "jobs/demonstrations.py", "jobs/planning.py", "scene/scene.py"} <= set(trees)
    for name, tree in trees.items():
        named = _code_strings(tree) & {"picking", "pressing", "pushing"}
        assert not named, f"sim/{name} switches on {named}"
    for name in trees:
        if name.startswith("scene/"):
            assert not any(m.startswith("sim.skills") for m in _imports(trees[name])), name
    assert not any(m.startswith("mccb.evaluation") for m in _imports(trees["jobs/demonstrations.py"]))

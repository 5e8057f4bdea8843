"""The calls of the release before sim/ was split into rooms keep working for a release, with a DeprecationWarning.

Module paths (``sim.limits``, ``sim.tracker``, ...), ``sim.track``'s keyword arguments that are now
parts of :class:`sim.RolloutSettings` and :class:`sim.Video`, ``Scene(robot_xml=)``, the keyword forms
of ``run_skill`` and ``benchmark``, ``sim.exceptions.InvalidInputError`` and ``--robot-xml``: each
still does what it did, and says what to use instead.
"""

from __future__ import annotations

import importlib
import json
import sys

import numpy as np
import pytest

import sim
from mccb.cli import main
from sim.exceptions import SimInputError
from sim.jobs.benchmark import benchmark
from sim.jobs.config import BenchmarkConfig, RunConfig
from sim.jobs.run import run_skill
from sim.moved import MOVED
from sim.robot.assets import asset_path
from sim.scene.scene import Scene
from sim.skills import PushingLayout
from sim.verdict import Limits


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_module_path_still_imports_and_warns(old):
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=MOVED[old].replace(".", r"\.")):
        module = importlib.import_module(old)
    new = importlib.import_module(MOVED[old])
    public = getattr(new, "__all__", [n for n in dir(new) if not n.startswith("_")])
    assert public
    for name in public:  # the same objects (a name computed when asked, as CHECK_NAMES, an equal one)
        a, b = getattr(module, name), getattr(new, name)
        assert a is b or (isinstance(a, tuple) and a == b), name


def test_the_old_exception_name_is_the_new_class():
    import sim.exceptions

    with pytest.warns(DeprecationWarning, match="SimInputError"):
        old = sim.exceptions.InvalidInputError
    assert old is SimInputError


def test_track_keeps_its_old_keywords(tmp_path):
    X, via = PushingLayout().scripted_path(30)
    layout = PushingLayout()
    limits = Limits(max_contact_force_n=25.0)
    new = sim.track(X, layout=layout, via_nodes=via, duration=4.0,
                    settings=sim.RolloutSettings(robot=asset_path("panda.xml"), limits=limits).with_via_tolerance(0.02))
    with pytest.warns(DeprecationWarning, match="RolloutSettings"):
        old = sim.track(X, layout=layout, via_nodes=via, duration=4.0, robot_xml=asset_path("panda.xml"), limits=limits,
                        via_tolerance=0.02, report=tmp_path / "r.json")
    assert old.report == new.report
    assert json.loads((tmp_path / "r.json").read_text()) == json.loads(json.dumps(new.report))
    with pytest.raises(SimInputError, match="not both"), pytest.warns(DeprecationWarning):
        sim.track(X, layout=layout, via_nodes=via, robot="embedded", robot_xml=asset_path("panda.xml"))
    with pytest.raises(TypeError, match="colour"):
        sim.track(X, layout=layout, via_nodes=via, colour="red")


def test_scene_keeps_robot_xml():
    with pytest.warns(DeprecationWarning, match="robot=PATH"):
        scene = Scene(None, robot_xml=asset_path("panda.xml"))
    assert scene.robot.source == asset_path("panda.xml")


def test_the_jobs_keep_their_keyword_forms():
    # the old form maps to the config (checked there: nothing runs for a bad scene count)
    with pytest.warns(DeprecationWarning, match="RunConfig"), pytest.raises(ValueError, match="at least 1"):
        run_skill("pushing", n_scenes=0, video="none")
    with pytest.warns(DeprecationWarning, match="BenchmarkConfig"), pytest.raises(ValueError, match="at least 1"):
        benchmark(skills=["pressing"], methods=["mccb"], n_scenes=0)
    from sim.jobs.run import _deprecated_config

    with pytest.warns(DeprecationWarning):
        config, executor = _deprecated_config("pressing", "local", {"n_scenes": 3, "seed": 2, "workers": 2,
                                                                   "prop_range": 0.03, "camera": "side"})
    assert executor is None and config.n_scenes == 3 and config.seed == 2 and config.executor.workers == 2
    assert config.placement.prop_range == 0.03 and config.rollout.camera == "side"
    assert isinstance(config, RunConfig) and isinstance(BenchmarkConfig(), BenchmarkConfig)


def test_robot_xml_on_the_command_line_still_works(tmp_path, capsys):
    X, via = PushingLayout().scripted_path(30)
    np.save(tmp_path / "x.npy", X)
    code = main(["sim", "track", str(tmp_path / "x.npy"), "--skill", "pushing", "--via-nodes", str(via[0]),
                 "--duration", "4", "--robot-xml", str(asset_path("panda.xml"))])
    assert code == 0
    assert "--robot-xml is deprecated; use --robot PATH" in capsys.readouterr().err

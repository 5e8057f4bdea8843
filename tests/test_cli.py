"""The one ``mccb`` command line: commands from entry points, one parser style, one error line, one exit policy."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from mccb.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _err_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


def test_version_is_the_one_in_pyproject(capsys):
    assert main(["--version"]) == 0
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert capsys.readouterr().out.strip() == f"mccb {version}"
    import mccb

    assert mccb.__version__ == version
    assert "__version__ = \"" not in (ROOT / "mccb" / "__init__.py").read_text()  # not typed twice


def test_the_core_cli_never_names_the_simulator():
    tree = ast.parse((ROOT / "mccb" / "cli.py").read_text())
    names = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    for word in ("sim", "run", "benchmark"):
        assert not any(s == word or f"mccb {word}" in s or f"{word}." in s for s in names), word
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not any(isinstance(n, ast.ImportFrom) and (n.module or "").startswith("sim") for n in imports)
    # the simulator's commands arrive through the entry-point group
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]["mccb.commands"]
    assert eps == {"sim.track": "sim.commands.track", "sim.demonstrate": "sim.commands.demonstrate",
                   "sim.scene": "sim.commands.scene", "run": "sim.commands.run", "benchmark.sim": "sim.commands.benchmark",
                   "compare": "sim.commands.compare", "stress": "sim.commands.stress"}


def test_help_lists_every_command(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for word in ("evaluate", "run", "sim", "benchmark", "compare", "stress"):
        assert f"\n    {word}" in out
    assert main(["sim", "--help"]) == 0
    out = capsys.readouterr().out
    assert "track" in out and "demonstrate" in out


@pytest.mark.parametrize("argv, prog, needle", [
    (["juggle"], "mccb", "invalid choice: 'juggle'"),
    (["sim"], "mccb sim", "choose a command: demonstrate, scene, track"),
    (["sim", "track"], "mccb sim track", "the following arguments are required"),
    (["run", "picking", "--seed=-1"], "mccb run", "argument --seed: expected an integer of at least 0"),
    (["run", "picking", "--seed", "-1"], "mccb run", "argument --seed"),
    (["run", "picking", "--scenes", "2.5"], "mccb run", "argument --scenes: expected an integer"),
    (["sim", "track", "x.npy", "--skill", "picking", "--via-nodes", "-1,64"], "mccb sim track",
     "argument --via-nodes: via nodes are node indices (0 or more), got '-1,64'"),
    (["sim", "demonstrate", "juggling", "--out", "x.mat"], "mccb sim demonstrate", "unknown skill 'juggling'"),
    (["benchmark", "sim", "--skills", "picking,wiping", "--out", "b"], "mccb benchmark sim",
     "unknown skill(s) wiping; choose from picking, pressing, pushing"),
    (["benchmark", "sim", "--workers", "0", "--out", "b"], "mccb benchmark sim", "argument --workers"),
    (["evaluate", "lasa", "--out", "e", "--methods", "mccb,gp"], "mccb evaluate", "unknown method(s) gp"),
])
def test_bad_command_lines_exit_2_with_one_line_naming_the_option(argv, prog, needle, tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = _err_line(capsys)
    assert err.startswith(f"{prog}: error: ") and needle in err, err
    assert list(tmp_path.iterdir()) == []  # refused at parse time: nothing written


def test_skill_choices_come_from_the_registry(monkeypatch, capsys, tmp_path):
    import sim.skills

    monkeypatch.setitem(sim.skills.SKILLS, "wiping", sim.skills.SKILLS["picking"])
    assert main(["run", "--help"]) == 0
    assert "picking, pressing, pushing, wiping" in capsys.readouterr().out
    monkeypatch.delitem(sim.skills.SKILLS, "wiping")
    assert main(["run", "wiping", "--out", str(tmp_path / "r")]) == 2
    assert "unknown skill 'wiping'" in _err_line(capsys)


def test_a_command_contributed_by_another_package(tmp_path):
    """One module and one entry-point line add a command, with the common error policy."""
    pkg = tmp_path / "toy_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "hello.py").write_text(
        "import mccb\nfrom mccb.commands import options\n"
        "HELP = 'say hello'\n"
        "def add_arguments(p):\n    options.add_seed(p)\n    p.add_argument('--fail', action='store_true')\n"
        "def run(args):\n"
        "    if args.fail:\n        raise mccb.InvalidInputError('no greeting\\ntoday')\n"
        "    print('hello', args.seed)\n    return 0\n")
    dist = tmp_path / "toy_pkg-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-pkg\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[mccb.commands]\ntoy.hello = toy_pkg.hello\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}

    def mccb(*args):
        return subprocess.run([sys.executable, "-m", "mccb.cli", *args], capture_output=True, text=True,
                              env=env, cwd=tmp_path, timeout=120)

    assert "toy" in mccb("--help").stdout
    ok = mccb("toy", "hello", "--seed", "3")
    assert ok.returncode == 0 and ok.stdout.strip() == "hello 3"
    bad = mccb("toy", "hello", "--fail")
    assert bad.returncode == 2 and bad.stderr == "mccb toy hello: error: no greeting today\n"
    parse = mccb("toy", "hello", "--seed=-4")
    assert parse.returncode == 2 and parse.stderr.startswith("mccb toy hello: error: argument --seed")


def test_sim_errors_are_mccb_errors():
    import mccb
    from sim import exceptions

    assert issubclass(exceptions.SimError, mccb.MCCBError)
    assert issubclass(exceptions.SimInputError, mccb.InvalidInputError)
    for name in ("InvalidTrajectoryError", "InvalidViaNodesError", "UnknownSkillError", "UnknownCameraError",
                 "InvalidLayoutError", "RobotModelError", "InvalidLimitsError"):
        cls = getattr(exceptions, name)
        assert issubclass(cls, mccb.InvalidInputError) and issubclass(cls, ValueError)
    assert issubclass(exceptions.RenderingUnavailableError, mccb.MCCBError)


def test_the_dispatcher_catches_the_mccb_tree_not_value_error():
    tree = ast.parse((ROOT / "mccb" / "cli.py").read_text())
    # main() catches every outcome and hands it to _report(), which maps the mccb tree, signals and the
    # environment to exit codes and re-raises the rest (a ValueError from numpy is a bug: its traceback)
    report = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "_report")
    checked = {n.id for call in ast.walk(report) if isinstance(call, ast.Call)
               and getattr(call.func, "id", None) == "isinstance" for n in ast.walk(call.args[1])
               if isinstance(n, ast.Name)}
    assert checked == {"Interrupted", "UsageError", "KeyboardInterrupt", "MCCBError", "MemoryError", "OSError",
                       "SystemExit"}
    assert any(isinstance(n, ast.Raise) for n in ast.walk(report))

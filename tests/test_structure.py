"""The tree keeps its shape: public names declared, settings as objects, imports at the top, one exception tree.

Static checks over the sources (``ast``) of ``mccb/`` and ``sim/``, so they see every module
whether or not a test imports it:

* every module declares its public names (``__all__``);
* no function takes more than :data:`MAX_PARAMETERS` parameters (settings travel as objects);
* an import inside a function is on :data:`DEFERRED`, with the reason it is deferred (an optional
  or heavy dependency, the speed of ``mccb --help``), and every entry there is still needed;
* exception types live in the two exceptions modules, one name each.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mccb", "sim")
#: The most parameters a function may take (``self``/``cls`` not counted).
MAX_PARAMETERS = 10
#: The modules exception types live in.
EXCEPTION_MODULES = ("mccb/exceptions.py", "sim/exceptions.py")

_HELP = "mccb --help loads every command module: MuJoCo and the jobs load only for the command chosen"
_MPL = "matplotlib (0.4 s to import) loads with the first figure; sim.report.figures.preload loads it before a pool forks"
_CORE_HELP = "mccb --help loads every command module: numpy, scipy and scikit-learn load only for the command chosen"
#: (module, imported module) -> why the import is inside a function.
DEFERRED: dict[tuple[str, str], str] = {
    ("mccb", "importlib.metadata"): "the version is read from the installed metadata when first asked for",
    ("mccb.cli", "importlib"): "the entry points are read after the signal handlers are in place (mccb.signals)",
    ("mccb.cli", "mccb.threads"): "threadpoolctl and numpy load after the signal handlers are in place (mccb.signals)",
    ("mccb.commands.evaluate", "mccb"): _CORE_HELP,
    ("mccb.commands.evaluate", "mccb.datasets"): _CORE_HELP,
    ("mccb.commands.evaluate", "mccb.evaluation"): _CORE_HELP,
    ("mccb.commands.evaluate", "mccb.evaluation.runner"): _CORE_HELP,
    ("mccb.commands.evaluate", "mccb.evaluation.plots"): "matplotlib loads only when figures are drawn (not with --no-plots)",
    ("mccb.commands.options", "mccb.datasets"): _CORE_HELP,
    ("mccb.commands.reproduce", "mccb.model"): _CORE_HELP,
    ("mccb.gmr", "sklearn.cluster"): "scikit-learn's KMeans (0.5 s to import) is needed to fit, not to load or reproduce a skill",
    ("mccb.methods", "mccb.model"): "the method table is read by mccb --help (the benchmark's --methods): an estimator loads "
                                    "when a method is made",
    ("mccb.methods", "mccb.baselines"): "the baselines (movement_primitives, the [eval] extra) load when one is made",
    ("mccb.metrics", "scipy.ndimage"): "only the swept error area's envelope needs scipy.ndimage (0.2 s to import)",
    ("mccb.progress", "tqdm"): "tqdm is an optional extra, and only a terminal shows its bar (a log gets lines)",
    ("mccb.parallel", "ray"): "Ray is an optional extra ([ray]), imported only when its executor is made",
    ("mccb.solvers", "cvxpy"): "cvxpy (1 s to import) is the reference solver, used only when the banded ones cannot answer",
    ("mccb.threads", "threadpoolctl"): "threadpoolctl inspects the loaded libraries at the first pinned block, after the "
                                       "signal handlers are in place",
    ("sim", "importlib"): "the top-level names load their modules when first used: `import sim.exceptions` "
                          "does not load MuJoCo",
    ("sim.commands", "sim"): _HELP,
    ("sim.commands", "sim.verdict.limits"): _HELP,
    ("sim.commands", "sim.api"): _HELP,
    ("sim.commands.benchmark", "sim.jobs.benchmark"): _HELP,
    ("sim.commands.benchmark", "sim.jobs.provenance"): _HELP,
    ("sim.commands.benchmark", "sim.jobs.regression"): _HELP,
    ("sim.commands.benchmark", "sim.report.junit"): _HELP,
    ("sim.commands.compare", "sim.report.compare"): _HELP,
    ("sim.commands.demonstrate", "sim.jobs.demonstrator"): _HELP,
    ("sim.commands.run", "sim.jobs.run"): _HELP,
    ("sim.commands.run", "sim.jobs.provenance"): _HELP,
    ("sim.commands.run", "sim.jobs.regression"): _HELP,
    ("sim.commands.run", "sim.report.junit"): _HELP,
    ("sim.commands.stress", "sim.jobs.axes"): _HELP,
    ("sim.commands.stress", "sim.jobs.stress"): _HELP,
    ("sim.commands.stress", "sim.jobs.regression"): _HELP,
    ("sim.commands.stress", "sim.report.junit"): _HELP,
    ("sim.commands.stress", "sim.report.stress"): _HELP,
    ("sim.commands.scene", "sim.jobs.demonstrations"): _HELP,
    ("sim.commands.scene", "sim.jobs.planning"): _HELP,
    ("sim.commands.track", "sim.control.trajectory"): _HELP,
    ("sim.commands.track", "sim.jobs.budget"): _HELP,
    ("sim.commands.track", "sim.robot.adapters"): _HELP,
    ("sim.commands.track", "sim.verdict.checks"): _HELP,
    ("sim.report.figures", "matplotlib"): _MPL,
    ("sim.report.figures", "matplotlib.pyplot"): _MPL,
    ("sim.report.figures", "matplotlib.collections"): _MPL,
    ("sim.report.figures", "matplotlib.lines"): _MPL,
    ("sim.report.figures", "matplotlib.ticker"): _MPL,
    ("sim.report.figures", "mpl_toolkits.mplot3d.art3d"): _MPL,
    ("sim.report.video", "matplotlib"): "only its font files are read, once a video is captioned",
    ("sim.report.video", "mujoco.egl"): "the OpenGL backend is chosen at run time; each loads its own library",
    ("sim.report.video", "mujoco.osmesa"): "the OpenGL backend is chosen at run time; each loads its own library",
}


def _sources():
    for top in PACKAGES:
        for path in sorted((ROOT / top).rglob("*.py")):
            if "__pycache__" not in path.parts:
                parts = list(path.relative_to(ROOT).with_suffix("").parts)
                if parts[-1] == "__init__":
                    parts.pop()
                yield ".".join(parts), path, ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _functions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def _deferred_imports(tree: ast.AST) -> set[str]:
    found = set()
    for fn in _functions(tree):
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and not node.level:
                found.add(node.module or "")
    return found


def test_every_module_declares_its_public_names():
    missing = [module for module, _path, tree in _sources()
               if not any(isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in n.targets)
                          for n in tree.body)]
    assert missing == []


def test_no_function_takes_more_than_ten_parameters():
    over = []
    for module, _path, tree in _sources():
        for fn in _functions(tree):
            a = fn.args
            params = [*a.posonlyargs, *a.args, *a.kwonlyargs]
            count = len(params) + (a.vararg is not None) + (a.kwarg is not None)
            if params and params[0].arg in ("self", "cls"):
                count -= 1
            if count > MAX_PARAMETERS:
                over.append(f"{module}.{fn.name} ({count})")
    assert over == []


def test_imports_inside_functions_are_the_listed_deferred_ones():
    found = {(module, target) for module, _path, tree in _sources() for target in _deferred_imports(tree)}
    assert sorted(found - set(DEFERRED)) == [], "import it at the top of the module, or list it here with a reason"
    assert sorted(set(DEFERRED) - found) == [], "no longer deferred: drop the entry"
    assert all(len(reason) > 20 for reason in DEFERRED.values())


def test_exception_types_live_in_the_exceptions_modules_one_name_each():
    defined: dict[str, list[str]] = {}
    for module, path, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and node.name.endswith(("Error", "Exception")) \
                    and not node.name.startswith("_"):
                defined.setdefault(node.name, []).append(path.relative_to(ROOT).as_posix())
    elsewhere = {name: files for name, files in defined.items() if set(files) - set(EXCEPTION_MODULES)}
    assert elsewhere == {}
    assert {name: files for name, files in defined.items() if len(files) > 1} == {}


def test_the_checks_see_the_tree():
    modules = {module for module, _path, _tree in _sources()}
    assert {"sim.api", "sim.verdict.checks", "mccb.model"} <= modules and len(modules) > 60

"""The layers hold: imports run downhill through the rooms, never in a circle, and the core never imports sim.

Static, over the source files (``ast``), so it sees every module whether or not a test imports it.
Imports that run when a module is imported (module level, outside ``if TYPE_CHECKING:``) must
form no circle at all, and neither may they counting function-local imports too
(:data:`KNOWN_DEFERRED_CIRCLES` is empty; an entry there would need a reason). The layering is
stronger: every import, wherever it is, goes from a room to the same room or one below it
(:data:`SIM_ROOMS`, :data:`MCCB_LAYERS`). For the rule "mccb never imports sim" every import
counts, wherever it is.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mccb", "sim")


def _modules() -> dict[str, Path]:
    found = {}
    for top in PACKAGES:
        for path in (ROOT / top).rglob("*.py"):
            if "__pycache__" in path.parts:
                continue
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(module: str, path: Path, modules: dict[str, Path], top_level_only: bool) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"

    def targets(node: ast.AST) -> set[str]:
        out = set()
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".") if is_package else module.split(".")[:-1]
                base = base[:len(base) - node.level + 1]
                pkg = ".".join(base + ([node.module] if node.module else []))
            else:
                pkg = node.module or ""
            for alias in node.names:
                sub = f"{pkg}.{alias.name}"
                out.add(sub if sub in modules else pkg)
        return out

    found: set[str] = set()

    def visit(body: list[ast.stmt]) -> None:
        for node in body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found.update(targets(node))
            elif isinstance(node, ast.If) and not _is_type_checking(node):
                visit(node.body)
                visit(node.orelse)
            elif isinstance(node, ast.Try):
                visit(node.body)
                for h in node.handlers:
                    visit(h.body)
                visit(node.orelse)
                visit(node.finalbody)

    if top_level_only:
        visit(tree.body)
    else:
        found.update(t for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) for t in targets(n))
    return found


def _graph(top_level_only: bool = True) -> dict[str, set[str]]:
    modules = _modules()
    return {m: {t for t in _imports(m, p, modules, top_level_only) if t in modules and t != m}
            for m, p in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def test_the_graph_is_read_from_the_sources():
    # The check only means something if it sees the imports that exist: a few known edges.
    graph = _graph()
    assert "mccb.exceptions" in graph["mccb.model"]
    assert "sim.exceptions" in graph["sim.api"]
    assert "mccb.exceptions" in graph["sim.exceptions"]


def test_the_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


#: Circles closed only by function-local imports, each named with who removes it (issue 10).
KNOWN_DEFERRED_CIRCLES: dict[tuple[str, ...], str] = {}


def test_no_import_circles_at_import_time():
    assert _cycles(_graph()) == []


def test_no_new_import_circles_through_deferred_imports():
    found = {tuple(c) for c in _cycles(_graph(top_level_only=False))}
    assert found - set(KNOWN_DEFERRED_CIRCLES) == set()


def test_the_core_never_imports_sim():
    offenders = {m: sorted(t for t in targets if t.split(".")[0] == "sim")
                 for m, targets in _graph(top_level_only=False).items() if m.split(".")[0] == "mccb"}
    offenders = {m: t for m, t in offenders.items() if t}
    assert offenders == {}
    # nor any module outside the tree: the core's source never names sim as a module
    for path in (ROOT / "mccb").rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] == "sim" for a in node.names), path
            elif isinstance(node, ast.ImportFrom) and not node.level:
                assert (node.module or "").split(".")[0] != "sim", path


def test_every_source_compiles_without_warnings():
    # an invalid escape in a docstring ("\top" is a tab and "op", "\Delta" a DeprecationWarning) garbles its maths
    import warnings

    root = Path(__file__).resolve().parents[1]
    sources = [p for d in ("mccb", "sim", "scripts", "tests") for p in sorted((root / d).rglob("*.py"))]
    assert len(sources) > 50
    for path in sources:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            compile(path.read_text(encoding="utf-8"), str(path), "exec")


#: sim's rooms, lowest first: a module may import from its own room and the rooms below it only.
#: (``sim`` itself, the package's ``__init__``, names the top-level API lazily and sits above all.)
SIM_ROOMS = ("sim.gl", "sim.exceptions", "sim.moved", "sim.robot", "sim.scene", "sim.control", "sim.skills",
             "sim.verdict", "sim.report", "sim.api", "sim.jobs", "sim.commands")
#: The core's layers, lowest first: the foundations every module uses, the library, the paper's
#: evaluation, and the command line.
MCCB_LAYERS = (("mccb.exceptions", "mccb.threads", "mccb.validation"), ("mccb",), ("mccb.evaluation",),
               ("mccb.commands", "mccb.cli"))


def _room(module: str, rooms) -> int | None:
    """The index of the room (or layer) holding ``module``: its longest matching prefix."""
    best, index = -1, None
    for i, names in enumerate(rooms):
        for name in (names,) if isinstance(names, str) else names:
            if (module == name or module.startswith(name + ".")) and len(name) > best:
                best, index = len(name), i
    return index


def _upward(graph: dict[str, set[str]], top: str, rooms) -> list[str]:
    return sorted(f"{m} -> {t}" for m, targets in graph.items() if m.split(".")[0] == top and m != top
                  for t in targets if t.split(".")[0] == top and t != top
                  and _room(t, rooms) is not None and _room(m, rooms) is not None
                  and _room(t, rooms) > _room(m, rooms))


def test_every_sim_module_lives_in_a_room_and_imports_only_downhill():
    graph = _graph(top_level_only=False)
    homeless = sorted(m for m in graph if m.startswith("sim.") and _room(m, SIM_ROOMS) is None)
    assert homeless == []
    assert _upward(graph, "sim", SIM_ROOMS) == []


def test_the_core_imports_only_downhill():
    graph = _graph(top_level_only=False)
    assert _upward(graph, "mccb", MCCB_LAYERS) == []


def test_the_layering_check_finds_an_upward_import():
    assert _upward({"sim.robot.model": {"sim.jobs.run"}, "sim.jobs.run": {"sim.robot.model"}}, "sim",
                   SIM_ROOMS) == ["sim.robot.model -> sim.jobs.run"]
    assert _room("sim.verdict.checks", SIM_ROOMS) > _room("sim.skills.base", SIM_ROOMS)


def test_at_most_six_modules_sit_directly_in_sim():
    direct = sorted(p.name for p in (ROOT / "sim").glob("*.py"))
    assert len(direct) <= 6, direct
    rooms = sorted(p.name for p in (ROOT / "sim").iterdir() if (p / "__init__.py").is_file())
    assert rooms == sorted(r.split(".")[1] for r in SIM_ROOMS if (ROOT / r.replace(".", "/")).is_dir())

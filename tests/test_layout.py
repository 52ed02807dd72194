"""The package's layout rules: no import circles (counting imports inside functions too), no module
in warp_rods/ over 500 lines, every field type exported from warp_rods.fields."""

from __future__ import annotations

import ast
import importlib
import inspect
import pathlib

import warp_rods

ROOT = pathlib.Path(warp_rods.__file__).parent
MAX_LINES = 500


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: pathlib.Path, known: set[str]) -> set[str]:
    """Package modules ``name`` imports anywhere in its source (module level or inside functions)."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in known:
                    found.add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # ``from . import fields`` imports the submodule
                sub = f"{target}.{alias.name}"
                if sub in known:
                    found.add(sub)
                elif target in known:
                    found.add(target)
    found.discard(name)
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Cycles found by a depth-first search of ``graph`` (module -> modules it imports)."""
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for dep in sorted(graph.get(m, ())):
            if state.get(dep) == 1:
                cycles.append(stack[stack.index(dep):] + [dep])
            elif dep not in state:
                visit(dep)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return cycles


def test_no_import_circles():
    """No module of warp_rods imports one that imports it back, directly or through others.
    Importing a submodule runs its parent package's __init__ first; that implicit edge is not
    counted, the explicit ones (at module level or inside functions) are."""
    mods = _modules()
    known = set(mods)
    graph = {m: _imports(m, p, known) for m, p in mods.items()}
    assert "warp_rods.terms.base" in graph["warp_rods.terms.magnetic"], "the walker missed an import"
    cycles = _cycles(graph)
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_walker_finds_a_planted_circle(tmp_path):
    """A function-level relative import is an edge, and a two-module circle is reported."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import x\n")
    (pkg / "b.py").write_text("def f():\n    from . import a\n    return a\n")
    known = {"pkg", "pkg.a", "pkg.b"}
    graph = {m: _imports(m, pkg / (m.split(".")[-1] + ".py"), known) for m in ("pkg.a", "pkg.b")}
    assert graph == {"pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}}
    assert _cycles(graph) == [["pkg.a", "pkg.b", "pkg.a"]]


def test_no_module_over_the_line_budget():
    long = {str(p.relative_to(ROOT)): n for p in ROOT.rglob("*.py") if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_every_field_type_is_exported():
    fields = importlib.import_module("warp_rods.fields")
    exported = {getattr(fields, n) for n in fields.__all__}
    for name, path in _modules().items():
        if not name.startswith("warp_rods.fields."):
            continue
        mod = importlib.import_module(name)
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            if obj.__module__ == name and issubclass(obj, fields.Field) and not obj.__name__.startswith("SumField_"):
                assert obj in exported, f"{name}.{obj.__name__} is a Field but not in warp_rods.fields.__all__"
    assert fields.RotatingFieldSchedule in exported and not issubclass(fields.RotatingFieldSchedule, fields.Field)


def test_package_root_holds_only_shared_utilities():
    """The folders show the architecture (rod, terms, fields, solvers, analysis, design, vessels,
    navigation, viewer): a new module belongs in one of them, not at the package root. Catches a
    module dropped at the root."""
    root = sorted(p.stem for p in ROOT.glob("*.py"))
    assert root == ["__init__", "_types", "validation"], root
    packages = sorted(p.name for p in ROOT.iterdir() if (p / "__init__.py").exists())
    assert packages == ["analysis", "design", "fields", "navigation", "rod", "solvers", "terms", "vessels", "viewer"]

"""Imports run downward: the package has no import cycle.

Every ``import`` and ``from ... import`` of a spacearm module is an edge,
including the ones inside functions (a function-local import does not break a
cycle, it only hides it) and excluding ``if TYPE_CHECKING:`` blocks (never
run).  Importing a package's submodule is an edge to the submodule, not to
the package.  The graph must be acyclic.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "spacearm"


def modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _runtime_nodes(tree: ast.AST):
    """Every node but those under ``if TYPE_CHECKING:``."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            stack.extend(node.orelse)
            continue
        yield node
        stack.extend(ast.iter_child_nodes(node))


def graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    def target(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, path in mods.items():
        for node in _runtime_nodes(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods
                         else node.module for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            for name in names:
                if name.split(".")[0] == "spacearm":
                    t = target(name)
                    if t and t != m:
                        edges[m].add(t)
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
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

    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def test_the_cycle_finder_finds_a_cycle_through_a_function_local_import():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(edges) == [["a", "b", "c"]]
    src = "def f():\n    from spacearm.x import y\n"
    tree = ast.parse(src)
    assert any(isinstance(n, ast.ImportFrom) for n in _runtime_nodes(tree))


def test_the_package_has_no_import_cycle():
    found = cycles(graph(modules()))
    assert not found, "import cycles: " + "; ".join(" <-> ".join(c) for c in found)


def test_no_package_exports_a_name_of_one_of_its_modules():
    """``from pkg.sub import f`` in a package's ``__init__`` while ``pkg`` also
    has a module ``f``: the first import of ``pkg.f`` replaces the function by
    the module (as happened with ``mission.grasp``), and code that called it
    fails depending on what was imported before."""
    found = []
    for init in SRC.rglob("__init__.py"):
        names = set()
        for node in ast.walk(ast.parse(init.read_text())):
            if isinstance(node, ast.ImportFrom):
                # ``from .simulate import simulate`` loads the module first, so the
                # name stays the function; ``from pkg import backends`` is the module
                last = (node.module or "").rsplit(".", 1)[-1]
                names |= {a.asname or a.name for a in node.names
                          if a.name != last and f"{node.module}.{a.name}" != (
                              f"spacearm.{init.parent.relative_to(SRC).as_posix()}"
                              .replace("/", ".") + f".{a.name}")}
            elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names.add(node.name)
        subs = {p.stem for p in init.parent.glob("*.py")} | {
            p.name for p in init.parent.iterdir() if (p / "__init__.py").is_file()}
        clash = (names & subs) - {"__init__"}
        found += [f"{init.parent.relative_to(SRC.parent)}: {n}" for n in sorted(clash)]
    assert not found, "names that are also modules: " + ", ".join(found)

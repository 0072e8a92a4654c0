"""The import graph of ``rif/`` and ``app/``: no cycle, and the layering holds.

Every ``import`` / ``from ... import`` statement of every module (module level and
inside functions alike) is read with ``ast``; an edge goes to the module imported
(``from pkg import name`` goes to ``pkg.name`` when that is a module, else to ``pkg``).
Importing a submodule also runs its packages' ``__init__``, but those edges are left
out: a package that re-exports its submodules would otherwise always be a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("rif", "app")
GUI = ("glfw", "imgui_bundle")
GL = ("moderngl", "glcontext")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """Every module ``name`` imports: known modules by name, others by top-level name."""
    is_package = path.name == "__init__.py"
    here = name.split(".") if is_package else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            for alias in node.names:
                child = f"{module}.{alias.name}" if module else alias.name
                out.add(child if child in known else module)
    return {m if m in known else m.split(".")[0] for m in out if m}


def _graph() -> dict[str, set[str]]:
    known = _modules()
    return {name: _imports(name, path, known) for name, path in known.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle among the known modules, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start] & graph.keys())))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(child) == 1:
                return [*path[path.index(child):], child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph[child] & graph.keys()))))
    return None


def test_the_walk_sees_the_imports():
    graph = _graph()
    assert "rif.core.relight" in graph["rif.gl.relighter"]
    assert "moderngl" in graph["rif.gl.context"]  # a lazy import, inside a function
    assert "rif.gl.passes" in graph["rif.gl.baseline"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_rif_never_imports_app_or_a_gui():
    for name, deps in _graph().items():
        if name.split(".")[0] == "rif":
            bad = sorted(d for d in deps if d.split(".")[0] == "app" or d in GUI)
            assert not bad, f"{name} imports {bad}"


def test_the_numpy_core_never_imports_gl():
    for name, deps in _graph().items():
        if name.split(".")[0] == "rif" and not name.startswith("rif.gl"):
            bad = sorted(d for d in deps if d in GL or d.startswith("rif.gl"))
            assert not bad, f"{name} imports {bad}"

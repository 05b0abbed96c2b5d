"""The package's layering, read from its source: module-level imports form no cycle, the core
(the problem definition and the plugin contracts) imports nothing above it, the built-in
plugins (models, obstacles, solvers) import only the core and each other, and an import
inside a function is one of the heavy dependencies or says why it is deferred (README,
"Layering and imports")."""

from __future__ import annotations

import ast
from pathlib import Path

import swarmpc
from swarmpc.framework import ROOMS

ROOT = Path(swarmpc.__file__).parent
#: the problem definition and the plugin contracts: what every plugin may import (the modules
#: of the room ``swarmpc.framework.core``)
CORE = {f"swarmpc.framework.core.{name}" for name in ROOMS["core"]} | {
    "swarmpc",  # the packages' __init__ (swarmpc's: the version, errors)
    "swarmpc.framework",
    "swarmpc.framework.core",
}
PLUGINS = ("swarmpc.models", "swarmpc.obstacles", "swarmpc.solvers")
#: third-party packages slow to import or optional at import: imported inside the function
#: that needs them (README, "Layering and imports"); any other import inside a function
#: carries a ``# deferred: <why>`` comment
HEAVY = {
    "PIL",
    "casadi",
    "dask",
    "distributed",
    "fcl",
    "llvmlite",
    "matplotlib",
    "mpl_toolkits",
    "numba",
    "scipy",
    "tomli_w",
}


def module_imports() -> dict[str, set[str]]:
    """Module -> the swarmpc modules it imports at module level (not inside functions, where
    an import is deferred on purpose: a heavy dependency, or an import cycle)."""
    names = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        names[name] = path
    graph: dict[str, set[str]] = {name: set() for name in names}
    for name, path in names.items():
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            else:
                continue
            graph[name] |= {t for t in targets if t in names and t != name}
    return graph


def test_module_level_imports_have_no_cycle():
    graph = module_imports()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            assert cycle is None, " -> ".join(cycle)
    assert len(graph) > 50  # the walk saw the package


def test_the_core_imports_nothing_above_it():
    graph = module_imports()
    for name in sorted(CORE):
        assert graph[name] <= CORE, (name, sorted(graph[name] - CORE))


def test_the_builtin_plugins_import_only_the_core_and_each_other():
    graph = module_imports()
    for name in sorted(n for n in graph if n.startswith(PLUGINS)):
        above = {t for t in graph[name] if t not in CORE and not t.startswith(PLUGINS)}
        assert not above, (name, sorted(above))


def deferred_imports_without_reason(root: Path = ROOT) -> list[str]:
    """``file:line`` of every import inside a function (at any depth) of the ``.py`` files
    under ``root`` that is neither of a :data:`HEAVY` package nor marked ``# deferred:`` on
    one of its lines."""
    bad: list[tuple[str, int]] = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for func in ast.walk(ast.parse(text)):
            if not isinstance(func, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(func):
                if isinstance(node, ast.Import):
                    tops = {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom):
                    tops = {(node.module or "").split(".")[0] if node.level == 0 else "."}
                else:
                    continue
                if tops <= HEAVY:
                    continue
                if any("# deferred:" in ln for ln in lines[node.lineno - 1 : node.end_lineno]):
                    continue
                bad.append((path.relative_to(root.parent).as_posix(), node.lineno))
    return [f"{name}:{line}" for name, line in sorted(set(bad))]


def test_imports_inside_functions_are_heavy_or_say_why(tmp_path):
    bad = deferred_imports_without_reason()
    assert not bad, (
        "import inside a function, neither of a heavy dependency nor marked "
        "'# deferred: <why>' (move it to the top of the module): " + ", ".join(bad)
    )
    # the walk finds one
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "m.py").write_text(
        "import math\n\n\ndef f():\n    import json\n    import numba\n"
        "    from os import path  # deferred: a reason\n\n    def g():\n"
        "        from pkg import m\n"
    )
    assert deferred_imports_without_reason(pkg) == ["pkg/m.py:5", "pkg/m.py:10"]

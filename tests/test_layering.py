"""The package's layering, read from its source: module-level imports form no cycle, the core
(the problem definition and the plugin contracts) imports nothing above it, the built-in
plugins (models, obstacles, solvers) import only the core and each other, a room of the
framework imports no room above it (:data:`ROOM_ORDER`) and none of the application, the
package imports by the rooms' paths (never the old flat ones), and an import inside a function
is one of the heavy dependencies or says why it is deferred (README, "Layering and
imports")."""

from __future__ import annotations

import ast
from pathlib import Path

import swarmpc
from swarmpc.framework import ALIASES, ROOMS

ROOT = Path(swarmpc.__file__).parent
#: the problem definition and the plugin contracts: what every plugin may import (the modules
#: of the room ``swarmpc.framework.core``)
CORE = {f"swarmpc.framework.core.{name}" for name in ROOMS["core"]} | {
    "swarmpc",  # the packages' __init__ (swarmpc's: the version, errors)
    "swarmpc.framework",
    "swarmpc.framework.core",
}
#: the rooms of ``swarmpc.framework``, lowest first: a room imports, at module level, only its
#: own modules and those of the rooms before it. The built-in plugins (:data:`PLUGINS`) sit
#: between the core and the mission (they import only the core), the application
#: (:data:`APPLICATION`) above every room
ROOM_ORDER = ("core", "mission", "control", "io", "analysis", "plugins")
#: the command line and the validation campaigns: no framework module imports them
APPLICATION = ("swarmpc.__main__", "swarmpc.cli", "swarmpc.commands", "swarmpc.validation")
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


def imported(node: ast.AST) -> list[str]:
    """The names an absolute import statement can bind a module to (``from a import b``: ``a``
    and ``a.b``); [] for any other node."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        return [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
    return []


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
            graph[name] |= {t for t in imported(node) if t in names and t != name}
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


def room(module: str) -> str | None:
    """The room of a module of ``swarmpc.framework`` (None: not in a room)."""
    parts = module.split(".")
    if parts[:2] == ["swarmpc", "framework"] and len(parts) > 2 and parts[2] in ROOM_ORDER:
        return parts[2]
    return None


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(module, import) of every module-level import of a room's module from a room above it,
    or from the application."""
    bad = []
    for name, targets in sorted(graph.items()):
        if (here := room(name)) is None:
            continue
        for t in sorted(targets):
            there = room(t)
            if t.startswith(APPLICATION) or (
                there is not None and ROOM_ORDER.index(there) > ROOM_ORDER.index(here)
            ):
                bad.append((name, t))
    return bad


def test_the_rooms_are_the_subpackages_of_the_framework():
    assert tuple(ROOMS) == ROOM_ORDER
    framework = ROOT / "framework"
    on_disk = {
        p.name: sorted(
            q.stem
            for q in p.iterdir()
            if q.name != "__init__.py" and (q.suffix == ".py" or (q / "__init__.py").is_file())
        )
        for p in framework.iterdir()
        if (p / "__init__.py").is_file()
    }
    assert on_disk == {name: sorted(mods) for name, mods in ROOMS.items()}
    assert [p.name for p in framework.glob("*.py")] == ["__init__.py"]


def test_a_room_imports_no_room_above_it():
    graph = module_imports()
    assert upward_imports(graph) == []
    assert {room(n) for n in graph} >= set(ROOM_ORDER)  # the walk saw every room
    # the check finds an upward import and an import of the application
    fake = {
        "swarmpc.framework.mission.m": {"swarmpc.framework.core.errors"},
        "swarmpc.framework.control.c": {"swarmpc.framework.io.scenario"},
        "swarmpc.framework.io.i": {"swarmpc.commands.run_cmd", "swarmpc.framework.io.s"},
    }
    assert upward_imports(fake) == [
        ("swarmpc.framework.control.c", "swarmpc.framework.io.scenario"),
        ("swarmpc.framework.io.i", "swarmpc.commands.run_cmd"),
    ]


def test_the_package_imports_no_old_flat_path():
    """The old paths (``swarmpc.framework.scenario``) are for users; inside swarmpc an import
    by an old path would hide from the checks above which room it reaches."""
    old = {f"swarmpc.framework.{name}" for name in ALIASES}
    bad = []
    for path in sorted(ROOT.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            for t in imported(node):
                if any(t == o or t.startswith(f"{o}.") for o in old):
                    bad.append(f"{path.relative_to(ROOT.parent).as_posix()}:{node.lineno} {t}")
    assert not bad, bad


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

"""The parts every plugin plugs into (imports no plugin module by name), in rooms.

One subpackage per room, lowest first; a room imports, at module level, only the rooms before
it (``tests/test_layering.py``):

core: mathops, kernel, problem, protocols, geometry, settings, errors, lazy, compile_cache, registry
mission: leader, formation, faults, workspace
control: priority, exchange, uav_controller, controller, holding, simulator
io: scenario, sections, overrides, shipped, toml_writer, generator, courses/
analysis: results, columns, metrics, certificate, recorded_flight, sampled_checks,
    continuous_checks, verify, figures, animation
plugins: contracts, contract_instances

What each room holds is its ``__init__``'s docstring.

The flat module paths of before stay importable: ``swarmpc.framework.<name>`` (and its
submodules, ``swarmpc.framework.courses.layout``) is the module of its room itself, not a copy
(``swarmpc.framework.faults is swarmpc.framework.mission.faults``), imported on first use by
the finder below; :data:`ALIASES` is the table.
"""

from __future__ import annotations

import importlib
import sys
from importlib.machinery import ModuleSpec
from types import ModuleType
from typing import Any

#: room -> the modules it holds, lowest room first
ROOMS: dict[str, tuple[str, ...]] = {
    "core": (
        "compile_cache",
        "errors",
        "geometry",
        "kernel",
        "lazy",
        "mathops",
        "problem",
        "protocols",
        "registry",
        "schema",
        "settings",
    ),
    "mission": ("faults", "formation", "leader", "workspace"),
    "control": ("controller", "exchange", "holding", "priority", "simulator", "uav_controller"),
    "io": ("courses", "generator", "overrides", "scenario", "sections", "shipped", "toml_writer"),
    "analysis": (
        "animation",
        "certificate",
        "columns",
        "continuous_checks",
        "figures",
        "metrics",
        "recorded_flight",
        "results",
        "sampled_checks",
        "verify",
    ),
    "plugins": ("contract_instances", "contracts"),
}
#: modules renamed in the move: old name -> name in its room
_RENAMED = {"contract_instances": "examples"}
#: modules written after the move into rooms (no old flat path)
_NEW = {
    "certificate",
    "continuous_checks",
    "exchange",
    "holding",
    "overrides",
    "recorded_flight",
    "sampled_checks",
    "schema",
    "sections",
    "shipped",
    "toml_writer",
}
#: old flat name -> the module's path under ``swarmpc.framework``
ALIASES: dict[str, str] = {
    _RENAMED.get(name, name): f"{room}.{name}"
    for room, names in ROOMS.items()
    for name in names
    if name not in _NEW
}


def _target(fullname: str) -> str | None:
    """The module that the old path ``fullname`` names (None: not an old path)."""
    prefix = f"{__name__}."
    if not fullname.startswith(prefix):
        return None
    head, dot, tail = fullname[len(prefix) :].partition(".")
    new = ALIASES.get(head)
    return None if new is None else f"{prefix}{new}{dot}{tail}"


class _AliasFinder:
    """Meta-path finder and loader of the old paths: loading one imports the module of its
    room and puts that module into ``sys.modules`` under the old name (the import system
    returns what ``sys.modules`` holds after ``exec_module``)."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> ModuleSpec | None:
        return None if _target(fullname) is None else ModuleSpec(fullname, self)

    def create_module(self, spec: ModuleSpec) -> None:
        return None

    def exec_module(self, module: ModuleType) -> None:
        sys.modules[module.__name__] = importlib.import_module(str(_target(module.__name__)))


def __getattr__(name: str) -> ModuleType:
    """``swarmpc.framework.<old name>`` as an attribute, before anything imported it."""
    if name in ALIASES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


sys.meta_path.insert(0, _AliasFinder())

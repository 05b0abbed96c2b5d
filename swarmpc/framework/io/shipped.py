"""The scenarios shipped with swarmpc (:mod:`swarmpc.scenarios`): their names and texts."""

from __future__ import annotations

import importlib.resources
import os
from typing import Any

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import suggest

__all__ = ["DEFAULT_SCENARIO", "is_shipped_name", "shipped_scenario_text", "shipped_scenarios"]

#: the shipped scenario loaded when no source is given
DEFAULT_SCENARIO = "paper"


def _scenario_dir() -> Any:
    return importlib.resources.files("swarmpc.scenarios")


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in :mod:`swarmpc.scenarios`, sorted."""
    return sorted(
        p.name[: -len(".toml")]
        for p in _scenario_dir().iterdir()
        if p.name.endswith(".toml") and p.is_file()
    )


def shipped_scenario_text(name: str) -> str:
    """The TOML text of the shipped scenario ``name``, verbatim (comments included).

    Raises
    ------
    ConfigurationError
        If no scenario of that name is shipped (the message lists the shipped names).
    """
    names = shipped_scenarios()
    if name not in names:
        raise ConfigurationError(
            f"no shipped scenario named '{name}'{suggest(name, names)} "
            f"(allowed: {', '.join(names)}; or give a path to a .toml file)"
        )
    return (_scenario_dir() / f"{name}.toml").read_text(encoding="utf-8")


def is_shipped_name(source: str) -> bool:
    """Does ``source`` name a shipped scenario (no path separator, no ``.toml`` suffix)?"""
    seps = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    return not any(s in source for s in seps) and not source.endswith(".toml")

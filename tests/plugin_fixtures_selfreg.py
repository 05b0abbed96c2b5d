"""A plugin module that registers a factory-made class while it is being imported."""

from __future__ import annotations

from plugin_fixtures import GoodSolver

from swarmpc.framework.core import registry


def _make_family_member() -> type:
    class Member(GoodSolver):
        name = "selfreg"

    return Member


Made = registry.solvers.register()(_make_family_member())

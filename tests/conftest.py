"""Test-session order: the long modules first.

The suite runs on two worker processes with whole files per worker (``--dist loadfile`` in
``pyproject.toml``). A worker that receives a long file last keeps the run going alone while
the other has finished, so the modules marked ``long`` are collected first, longest first,
and pytest-xdist's own reordering (by number of tests) is off (``--no-loadscope-reorder``).

``@pytest.mark.long(seconds=S)`` (module-level ``pytestmark``) states the module's approximate
cost on the 2-core target machine with the compiled kernels cached; it orders the run and lets
``pytest -m "not long"`` run the quick part alone. Nothing asserts a time.
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "long(seconds): a module whose tests take about `seconds` together; run first",
    )


def _cost(item: pytest.Item) -> float:
    mark = item.get_closest_marker("long")
    if mark is None:
        return 0.0
    return float(mark.kwargs.get("seconds", mark.args[0] if mark.args else 1.0))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    # stable: the files keep their order among equals, the tests their order within a file
    items.sort(key=lambda item: -_cost(item))

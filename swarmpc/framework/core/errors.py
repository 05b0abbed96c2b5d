"""Exception hierarchy of swarmpc.

Every error a user can cause derives from :class:`SwarmpcError` and also from the builtin
exception it specialises, so ``except ValueError`` keeps working for callers that do not know
swarmpc (the python-control / nevergrad convention).
"""

from __future__ import annotations


class SwarmpcError(Exception):
    """Base class of every swarmpc error."""


class ConfigurationError(SwarmpcError, ValueError):
    """A scenario, option or argument is invalid.

    Parameters
    ----------
    message
        What is wrong and what is allowed.
    path
        Dotted key path of the offending field (``"obstacles[2].radius_m"``), if any.
    source
        File the value came from, if any.
    """

    def __init__(self, message: str, path: str | None = None, source: str | None = None):
        self.path = path
        self.source = source
        self.reason = message
        parts = []
        if source:
            parts.append(str(source))
        if path:
            parts.append(path)
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class PluginError(SwarmpcError, LookupError):
    """A plugin is unknown, duplicated, broken or violates its contract."""


class MissingDependencyError(SwarmpcError, ImportError):
    """An optional dependency needed by the requested feature is not installed."""


class SolverError(SwarmpcError, RuntimeError):
    """A solver could not produce any control (after every documented fallback)."""

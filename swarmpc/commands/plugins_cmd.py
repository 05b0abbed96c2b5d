"""``swarmpc plugins``: list every registered plugin and where it came from.

The listing reads the registries' entries only (names, ``"module:Class"`` targets, origins);
no plugin module is imported, so no heavy optional dependency is loaded.
"""

from __future__ import annotations

import argparse

from swarmpc.framework.core import registry

#: heading -> registry, in display order
_KINDS = (
    ("models", registry.models),
    ("obstacles", registry.obstacles),
    ("solvers", registry.solvers),
)


def format_plugins() -> str:
    """The plugin listing as text: one section per kind, one aligned line per plugin.

    Returns
    -------
    str
        Lines ``"  name  module:Class  origin"``; a name claimed by two origins is followed
        by an indented ``conflict:`` line.
    """
    sections = [(title, reg.group, reg.entries()) for title, reg in _KINDS]
    records = [r for _, _, recs in sections for r in recs]
    w_name = max((len(r.name) for r in records), default=4)
    w_target = max((len(r.target) for r in records), default=6)
    lines: list[str] = []
    for title, group, recs in sections:
        lines.append(f"{title} (entry-point group {group}):")
        if not recs:
            lines.append("  (none)")
        for r in recs:
            lines.append(f"  {r.name:<{w_name}}  {r.target:<{w_target}}  {r.origin}".rstrip())
            if r.conflict:
                lines.append(f"  {'':<{w_name}}  conflict: {r.conflict}")
    return "\n".join(lines)


def cmd_plugins(args: argparse.Namespace) -> int:
    """Print the registered models, obstacles and solvers; return exit code 0.

    Parameters
    ----------
    args
        Parsed arguments of ``swarmpc plugins`` (none are used).
    """
    print(format_plugins())
    return 0

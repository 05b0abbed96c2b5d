"""``swarmpc cache info|clear``: the disk cache of compiled kernels.

See :mod:`swarmpc.framework.core.compile_cache` for what is kept, where, and when an entry is
rebuilt.
"""

from __future__ import annotations

import argparse

from swarmpc.framework.core import compile_cache
from swarmpc.framework.core.errors import ConfigurationError


def _megabytes(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def cmd_cache(args: argparse.Namespace) -> int:
    """Print the cache location and size (``info``) or empty it (``clear``); exit code 0.

    Parameters
    ----------
    args
        ``cache_command`` (``"info"`` or ``"clear"``) and, for ``clear``, ``all_versions``.
    """
    command = getattr(args, "cache_command", None)
    if command == "info":
        i = compile_cache.info()
        state = "on" if i.enabled else f"off ({compile_cache.CACHE_SWITCH_VARIABLE}=off)"
        print(f"path: {i.path}")
        print(f"disk cache: {state}")
        print(f"entries: {i.entries} compiled kernels, {_megabytes(i.size_bytes)}")
        others = ", ".join(i.other_versions) if i.other_versions else "none"
        print(f"other swarmpc versions cached beside it: {others}")
        print(
            f"override the location with {compile_cache.CACHE_DIR_VARIABLE}=DIR; "
            "`swarmpc cache clear` empties it"
        )
        return 0
    if command == "clear":
        n = compile_cache.clear(all_versions=bool(getattr(args, "all_versions", False)))
        where = compile_cache.cache_dir()
        scope = where.parent.parent if getattr(args, "all_versions", False) else where
        print(f"removed {n} files from {scope}")
        return 0
    raise ConfigurationError(f"unknown cache command {command!r} (allowed: info, clear)", "cache")

"""Installing an example plugin package the way a user would, for the plugin tests.

``install(plugin_dir, root)`` runs ``pip install --no-deps --target root/site`` on a copy of
the package; ``env_with(site)`` is the environment of a subprocess that sees it;
``imported_from(site, name)`` imports the installed module in this process (a context).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import importlib.util
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest


def builds_wheels_without_isolation() -> bool:
    """This interpreter's setuptools can build a wheel without pip's isolated environment
    (read from the installed metadata: importing setuptools here would patch distutils)."""
    try:
        version = importlib.metadata.version("setuptools")
    except importlib.metadata.PackageNotFoundError:
        return False
    if importlib.util.find_spec("wheel") is not None:
        return True
    return tuple(int(p) for p in re.findall(r"\d+", version)[:2]) >= (70, 1)


def install(plugin_dir: Path, root: Path) -> Path:
    """pip-install a copy of ``plugin_dir`` into ``root / "site"``; returns the site."""
    src = root / "src"
    shutil.copytree(
        plugin_dir,
        src,
        ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__", ".ruff_cache"),
    )
    cmd = [sys.executable, "-m", "pip", "install", "--no-deps", "--target", str(root / "site")]
    if builds_wheels_without_isolation():
        cmd.append("--no-build-isolation")
    proc = subprocess.run(
        [*cmd, str(src)], capture_output=True, text=True, cwd=root, timeout=600, check=False
    )
    assert proc.returncode == 0, f"{' '.join(cmd)} failed:\n{proc.stdout}\n{proc.stderr}"
    return root / "site"


def env_with(site: Path | None) -> dict[str, str]:
    """``os.environ`` with ``site`` first on PYTHONPATH."""
    env = dict(os.environ)
    if site is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), env.get("PYTHONPATH")) if p)
    return env


@contextlib.contextmanager
def imported_from(site: Path, name: str) -> Iterator[ModuleType]:
    """Module ``name`` imported from the installed copy (``site`` on sys.path meanwhile)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(site))
        module = importlib.import_module(name)
        assert Path(module.__file__).is_relative_to(site)
        yield module
    for m in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        del sys.modules[m]

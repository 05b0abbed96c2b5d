"""Lazy import of heavy optional dependencies with a message naming the missing package."""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from swarmpc.framework.core.errors import MissingDependencyError

#: import name -> (pip package name, what needs it)
_PACKAGES = {
    "casadi": ("casadi", "the IPOPT solver and the symbolic problem"),
    "fcl": ("python-fcl", "exact geometric checks (FCL collision objects)"),
    "numba": ("numba", "the compiled numeric problem and the population solvers"),
    "matplotlib": ("matplotlib", "figures"),
}


def require(module: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingDependencyError` naming the pip package.

    Parameters
    ----------
    module
        Import name, e.g. ``"casadi"`` or ``"fcl"``.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        pip_name, what = _PACKAGES.get(module, (module, "this feature"))
        if importlib.util.find_spec(module.split(".")[0]) is None:
            state = "which is not installed"
        else:  # installed, but its import failed (a broken install, a missing library)
            state = f"which is installed but failed to import ({type(exc).__name__}: {exc})"
        raise MissingDependencyError(
            f"{what} needs the package '{pip_name}', {state}: pip install {pip_name}"
        ) from exc

"""One scalar math vocabulary, three backends: numpy, numba and CasADi.

Every cost term, constraint, signed distance and motion model in swarmpc is written once, as
plain scalar code over the names defined here (``sqrt``, ``sin``, ``fmax``, ``select`` ...).
:func:`specialise` re-binds those names in a function's globals to one backend:

``"numpy"``
    element-wise over arrays (broadcasting); used for batched analytic geometry and tests;
``"numba"``
    scalar ``math`` functions, and the function is compiled with :func:`numba.njit`; used for
    the population solvers, which evaluate thousands of candidates per MPC step;
``"casadi"``
    CasADi SX operations; the same code then yields the symbolic expression that IPOPT
    differentiates (one definition, two consumers).

Rules for code written over this vocabulary: no Python ``if`` on a value that may be symbolic
(use :func:`select`), indexing ``a[i]`` / ``a[i, j]`` only, loops over Python or numba ints.
The one exception is a branch guarded by :data:`lazy_branches` (``if lazy_branches and c:``),
True only for numba: it may skip work whose result the other branch would discard through a
:func:`select` on the same ``c`` (so every backend computes the same values, the compiled one
faster).
Calling such a function directly (without :func:`specialise`) uses the numpy backend.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmpc.framework.core import compile_cache
from swarmpc.framework.core.lazy import require

pi = math.pi

#: True only in the numba backend, where a Python ``if`` on a value is allowed (see above)
lazy_branches = False


def sqrt(x):
    """Square root."""
    return np.sqrt(x)


def sin(x):
    """Sine (radians)."""
    return np.sin(x)


def cos(x):
    """Cosine (radians)."""
    return np.cos(x)


def atan2(y, x):
    """Four-quadrant arc tangent."""
    return np.arctan2(y, x)


def fabs(x):
    """Absolute value."""
    return np.abs(x)


def fmax(a, b):
    """Element-wise maximum."""
    return np.maximum(a, b)


def fmin(a, b):
    """Element-wise minimum."""
    return np.minimum(a, b)


def floor(x):
    """Floor."""
    return np.floor(x)


def select(cond, a, b):
    """``a`` where ``cond`` holds, else ``b`` (both are evaluated)."""
    return np.where(cond, a, b)


_NAMES = (
    "sqrt",
    "sin",
    "cos",
    "atan2",
    "fabs",
    "fmax",
    "fmin",
    "floor",
    "select",
    "lazy_branches",
)


def _numpy_namespace() -> dict[str, Any]:
    return {name: globals()[name] for name in _NAMES}


def _numba_namespace() -> dict[str, Any]:
    numba = require("numba")

    @numba.njit(inline="always")
    def _fmax(a, b):
        return a if a > b else b

    @numba.njit(inline="always")
    def _fmin(a, b):
        return a if a < b else b

    @numba.njit(inline="always")
    def _select(c, a, b):
        return a if c else b

    return {
        "sqrt": math.sqrt,
        "sin": math.sin,
        "cos": math.cos,
        "atan2": math.atan2,
        "fabs": math.fabs,
        "fmax": _fmax,
        "fmin": _fmin,
        "floor": math.floor,
        "select": _select,
        "lazy_branches": True,
    }


def _casadi_namespace() -> dict[str, Any]:
    ca = require("casadi")
    return {
        "sqrt": ca.sqrt,
        "sin": ca.sin,
        "cos": ca.cos,
        "atan2": ca.atan2,
        "fabs": ca.fabs,
        "fmax": ca.fmax,
        "fmin": ca.fmin,
        "floor": ca.floor,
        "select": lambda c, a, b: ca.if_else(c, a, b),
        "lazy_branches": False,
    }


_NAMESPACES: dict[str, dict[str, Any]] = {}
_CACHE: dict[tuple, Callable] = {}
BACKENDS = ("numpy", "numba", "casadi")


def namespace(backend: str) -> dict[str, Any]:
    """The name -> implementation mapping of ``backend`` (built once per process)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend not in _NAMESPACES:
        builder = {
            "numpy": _numpy_namespace,
            "numba": _numba_namespace,
            "casadi": _casadi_namespace,
        }[backend]
        _NAMESPACES[backend] = builder()
    return _NAMESPACES[backend]


def specialise(
    func: Callable, backend: str, extra: dict[str, Any] | None = None, **njit_options: Any
) -> Callable:
    """Return ``func`` with the math vocabulary (and ``extra`` globals) bound to ``backend``.

    Parameters
    ----------
    func
        A plain Python function written over this module's names.
    backend
        ``"numpy"``, ``"numba"`` or ``"casadi"``.
    extra
        Further global names to re-bind (e.g. a motion model's step function, already
        specialised to the same backend). Keys must be names used by ``func``.
    **njit_options
        Passed to :func:`numba.njit` for the numba backend.

    Returns
    -------
    callable
        For ``"numba"`` a compiled dispatcher (compiled lazily on first call, or loaded from
        the disk cache of :mod:`swarmpc.framework.core.compile_cache`), otherwise a Python
        function. Results are cached per (func, backend, extra) in the process.
    """
    extra = extra or {}
    key = (func, backend, tuple(sorted((k, id(v)) for k, v in extra.items())))
    if key in _CACHE:
        return _CACHE[key]
    glb = dict(func.__globals__)
    glb.update(namespace(backend))
    glb.update(extra)
    new = types.FunctionType(func.__code__, glb, func.__name__, func.__defaults__, func.__closure__)
    new.__doc__ = func.__doc__
    new.__qualname__ = func.__qualname__
    if backend == "numba":
        numba = require("numba")

        opts = {"error_model": "numpy", "cache": False}
        opts.update(njit_options)
        ident, content = compile_cache.specialisation_hashes(func, backend, extra, opts)
        # numba names a compiled function's symbols "<qualname>$<per-process counter>": two
        # specialisations of one function, compiled in different processes and loaded from
        # the disk cache into a third, could then carry the same symbol, and the JIT linker
        # binds every call to whichever was loaded first (a run then depended on what the
        # process had flown before). The specialisation's hash in the name keeps them apart.
        new.__qualname__ = f"{func.__qualname__}__{ident[:16]}"
        new = numba.njit(**opts)(new)
        # each specialisation has its own entry on disk (swarmpc.framework.core.compile_cache)
        compile_cache.attach(new, ident, content)
    _CACHE[key] = new
    return new

"""Compiled numba kernels kept on disk, so that the next process starts in seconds.

Every numba function swarmpc compiles is a *specialisation* (:func:`swarmpc.framework.core.mathops.
specialise`): plain scalar code whose globals are re-bound to a motion model, an obstacle-kind
table, a search loop. numba's own ``cache=True`` keys an entry by the source file and the
function's byte code only, so two specialisations of one function would share an entry, and
functions built with ``exec`` (the obstacle dispatch) or with re-bound globals cannot be cached
at all. This module gives each specialisation its own entry:

* the entry's **name** is a hash of the specialisation's identity (function, backend, compile
  options and the identity of every re-bound global, recursively);
* the entry's **stamp** is a hash of everything its machine code depends on: the source of the
  whole ``swarmpc`` package, the source files of the plugin classes and helpers it binds (their
  files' contents), and the Python, numba, llvmlite and NumPy versions; numba adds the CPU name
  and features to the key of every entry. A stamp that differs means stale: the entry is
  compiled again and overwritten, never trusted;
* a corrupt or unreadable entry is dropped and rebuilt; a cache directory that cannot be written
  leaves the process running without it;
* writes go to a unique temporary file renamed into place (numba's writer), so two processes
  filling the cache at once each leave a complete entry.

Location: ``$SWARMPC_CACHE_DIR`` if set, else the platform cache directory (``$XDG_CACHE_HOME``
or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows) under
``swarmpc/<version>``. ``SWARMPC_CACHE=off`` switches the disk cache off (every process compiles).
``swarmpc cache info`` and ``swarmpc cache clear`` inspect and empty it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import os
import shutil
import sys
import threading
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import swarmpc
from swarmpc import __version__
from swarmpc.framework.core.lazy import require

#: environment variable naming the cache directory
CACHE_DIR_VARIABLE = "SWARMPC_CACHE_DIR"
#: environment variable switching the disk cache off (``off``, ``0``, ``no``, ``false``)
CACHE_SWITCH_VARIABLE = "SWARMPC_CACHE"

_LOCK = threading.Lock()
_FILE_HASHES: dict[str, str] = {}
_PACKAGE_HASH: list[str] = []
#: id(compiled object) -> (identity hash, content hash) of registered specialisations
_REGISTERED: dict[int, tuple[str, str, Any]] = {}


def _sha(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode("utf-8", "surrogatepass"))
        h.update(b"\0")
    return h.hexdigest()


def enabled() -> bool:
    """Whether compiled kernels are read from and written to disk in this process."""
    return os.environ.get(CACHE_SWITCH_VARIABLE, "on").strip().lower() not in (
        "off",
        "0",
        "no",
        "false",
    )


def _platform_cache_root() -> Path:
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
        return Path(base)
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")


def cache_dir() -> Path:
    """The directory of this swarmpc version's compiled kernels (not created here)."""
    override = os.environ.get(CACHE_DIR_VARIABLE, "").strip()
    root = Path(override).expanduser() if override else _platform_cache_root() / "swarmpc"
    return root / __version__ / "numba"


def _file_hash(path: str) -> str:
    if path not in _FILE_HASHES:
        try:
            _FILE_HASHES[path] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            _FILE_HASHES[path] = "unreadable"
    return _FILE_HASHES[path]


def package_hash() -> str:
    """Hash of every ``.py`` file of the installed ``swarmpc`` package and of the versions of
    Python, numba, llvmlite and NumPy (computed once per process)."""
    if not _PACKAGE_HASH:
        import llvmlite  # deferred: llvmlite (heavy)
        import numba  # deferred: numba (heavy)
        import numpy  # deferred: numpy (slow to import; `swarmpc cache` does not need it)

        root = Path(swarmpc.__file__).parent
        parts = [sys.version, numba.__version__, llvmlite.__version__, numpy.__version__]
        for f in sorted(root.rglob("*.py")):
            parts += [f.relative_to(root).as_posix(), _file_hash(str(f))]
        _PACKAGE_HASH.append(_sha(*parts))
    return _PACKAGE_HASH[0]


def _code_files(func: Any, seen: set[int]) -> list[str]:
    """Source files a plain function depends on: its own, and (recursively) those of the
    functions and jitted functions its globals name."""
    code = getattr(func, "__code__", None)
    if code is None or id(func) in seen:
        return []
    seen.add(id(func))
    out = [code.co_filename]
    glb = getattr(func, "__globals__", {})
    for name in code.co_names:
        val = glb.get(name)
        inner = getattr(val, "py_func", val)
        if isinstance(inner, types.FunctionType):
            out += _code_files(inner, seen)
    return out


def fingerprint(obj: Any) -> tuple[str, str]:
    """(identity, content) hashes of a value re-bound into a specialisation.

    A registered specialisation carries its own; a plain function is named by module and
    qualified name and its content is the hash of its source files (or, without a file, of its
    byte code and constants); any other value (ints, tuples of ints) by its ``repr``.
    """
    reg = _REGISTERED.get(id(obj))
    if reg is not None and reg[2] is obj:
        return reg[0], reg[1]
    inner = getattr(obj, "py_func", obj)
    if isinstance(inner, types.FunctionType):
        ident = _sha("function", inner.__module__ or "", inner.__qualname__)
        files = sorted(set(_code_files(inner, set())))
        parts = []
        for f in files:
            parts.append(_file_hash(f) if os.path.isfile(f) else "nofile:" + f)
        code = inner.__code__
        parts += [code.co_code.hex(), repr(code.co_consts)]
        return ident, _sha(*parts)
    if isinstance(obj, type):
        ident = _sha("class", obj.__module__, obj.__qualname__)
        try:
            src = inspect.getsourcefile(obj) or ""
        except TypeError:
            src = ""
        return ident, _file_hash(src) if src else ident
    text = repr(obj)
    return _sha("value", text), _sha(text)


def specialisation_hashes(
    func: Callable, backend: str, extra: dict[str, Any], options: dict[str, Any]
) -> tuple[str, str]:
    """(identity, content) hashes of ``specialise(func, backend, extra, **options)``."""
    fid, fcon = fingerprint(func)
    ids = [fid, backend, repr(sorted(options.items()))]
    cons = [package_hash(), fcon]
    for name in sorted(extra):
        eid, econ = fingerprint(extra[name])
        ids += [name, eid]
        cons += [name, econ]
    return _sha(*ids), _sha(*cons)


def register(obj: Any, ident: str, content: str) -> None:
    """Record the hashes of a compiled specialisation (used when it is bound into another)."""
    with _LOCK:
        _REGISTERED[id(obj)] = (ident, content, obj)


def _cache_classes() -> tuple[type, type]:
    from numba.core.caching import (  # deferred: numba (heavy)
        CompileResultCacheImpl,
        FunctionCache,
        IndexDataCacheFile,
        _CacheLocator,
    )

    class Locator(_CacheLocator):
        """Entries live in :func:`cache_dir`; the stamp is the content hash."""

        def __init__(self, path: Path, stamp: str, disambiguator: str, py_file: str) -> None:
            self._path = str(path)
            self._stamp = stamp
            self._disambiguator = disambiguator
            self._py_file = py_file

        def ensure_cache_path(self) -> None:
            os.makedirs(self._path, exist_ok=True)

        def get_cache_path(self) -> str:
            return self._path

        def get_source_stamp(self) -> str:
            return self._stamp

        def get_disambiguator(self) -> str:
            return self._disambiguator

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> None:  # pragma: no cover
            return None

    class Impl(CompileResultCacheImpl):
        def __init__(self, py_func: Any, ident: str, content: str) -> None:
            self._lineno = py_func.__code__.co_firstlineno
            self._locator = Locator(cache_dir(), content, ident[:20], py_func.__code__.co_filename)
            name = "".join(c for c in py_func.__qualname__ if c.isalnum() or c in "_.")
            self._filename_base = self.get_filename_base(name, getattr(sys, "abiflags", ""))

    class KernelCache(FunctionCache):
        """numba's function cache with swarmpc's entry name and stamp; a broken entry is
        rebuilt and an unwritable directory is skipped."""

        def __init__(self, py_func: Any, ident: str, content: str) -> None:
            self._name = repr(py_func)
            self._py_func = py_func
            self._impl = Impl(py_func, ident, content)
            self._cache_path = self._impl.locator.get_cache_path()
            self._cache_file = IndexDataCacheFile(
                cache_path=self._cache_path,
                filename_base=self._impl.filename_base,
                source_stamp=content,
            )
            self.enable()

        def load_overload(self, sig: Any, target_context: Any) -> Any:
            try:
                return super().load_overload(sig, target_context)
            except Exception:  # noqa: BLE001 - a corrupt entry of any kind is rebuilt
                _drop(Path(self._cache_path), self._impl.filename_base)
                return None

        def save_overload(self, sig: Any, data: Any) -> None:
            try:
                super().save_overload(sig, data)
            except Exception:  # noqa: BLE001 - read-only or full disk: run on without it
                _drop(Path(self._cache_path), self._impl.filename_base)

    return Locator, KernelCache


def _drop(path: Path, base: str) -> None:
    for f in path.glob(base + ".*"):
        try:
            f.unlink()
        except OSError:
            pass


_CLASSES: list[type] = []


def attach(dispatcher: Any, ident: str, content: str) -> None:
    """Give a numba dispatcher its disk entry (no-op when the cache is switched off)."""
    register(dispatcher, ident, content)
    if not enabled():
        return
    with _LOCK:
        if not _CLASSES:
            _CLASSES.extend(_cache_classes())
    dispatcher._cache = _CLASSES[1](dispatcher.py_func, ident, content)


def cached_njit(py_func: Callable, ident: str, content: str, **options: Any) -> Callable:
    """``numba.njit(**options)(py_func)`` with a disk entry named ``ident``, stamped
    ``content`` (for functions generated at run time, e.g. the obstacle dispatch)."""
    numba = require("numba")
    ident = _sha("generated", ident, repr(sorted(options.items())))
    # a name of its own for its compiled symbols (see swarmpc.framework.core.mathops.specialise)
    py_func.__qualname__ = f"{py_func.__qualname__}__{ident[:16]}"
    disp = numba.njit(**options)(py_func)
    attach(disp, ident, _sha(package_hash(), content))
    return disp


@dataclasses.dataclass(frozen=True)
class CacheInfo:
    """What :func:`info` reports.

    Attributes
    ----------
    path
        The cache directory of this swarmpc version.
    enabled
        False when ``SWARMPC_CACHE=off``.
    entries
        Number of compiled entries (``.nbc`` files).
    size_bytes
        Bytes on disk under ``path``.
    other_versions
        Cache directories of other swarmpc versions beside it.
    """

    path: Path
    enabled: bool
    entries: int
    size_bytes: int
    other_versions: tuple[str, ...]


def info() -> CacheInfo:
    """Location, entry count and size of the disk cache."""
    path = cache_dir()
    files = list(path.glob("*")) if path.is_dir() else []
    version_dir = path.parent
    others = tuple(
        sorted(
            p.name
            for p in (version_dir.parent.glob("*") if version_dir.parent.is_dir() else [])
            if p.is_dir() and p != version_dir
        )
    )
    return CacheInfo(
        path=path,
        enabled=enabled(),
        entries=sum(1 for f in files if f.suffix == ".nbc"),
        size_bytes=sum(f.stat().st_size for f in files if f.is_file()),
        other_versions=others,
    )


def clear(all_versions: bool = False) -> int:
    """Delete this version's compiled entries (every version's with ``all_versions``);
    returns the number of files removed."""
    path = cache_dir()
    target = path.parent.parent if all_versions else path
    if not target.is_dir():
        return 0
    n = sum(1 for f in target.rglob("*") if f.is_file())
    shutil.rmtree(target, ignore_errors=True)
    return n

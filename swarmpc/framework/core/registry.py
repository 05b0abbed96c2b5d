"""Plugin registries: one per kind (motion models, obstacles, solvers).

A registry maps a name to a plugin class. Entries come from four places, all kept lazy (a
plugin module is imported only when its name is looked up with :meth:`Registry.get`):

``builtin``
    The plugins shipped with swarmpc, from :data:`BUILTINS` (the one table of built-ins; a
    test checks that it equals the entry-point tables of swarmpc's own ``pyproject.toml``, so
    an installed swarmpc and a bare source tree find the same plugins).
``entry point (dist 1.2)``
    Entry points of the groups ``swarmpc.models``, ``swarmpc.obstacles``, ``swarmpc.solvers``
    of every installed distribution, discovered once, on the first lookup (:meth:`get`,
    :meth:`names`, :meth:`entries`, ``in``). Discovery reads the entry point's value string
    only. An entry point whose value equals the target already registered under its name is
    the same plugin, not a duplicate (so swarmpc's own entry points merge with the built-ins).
``register() in module m``
    Classes decorated with :meth:`Registry.register`.
``add_lazy()``
    ``"module:Class"`` strings added with :meth:`Registry.add_lazy`.

A name claimed twice for different targets is a :class:`~swarmpc.framework.core.errors.PluginError`
naming both origins: at decoration / :meth:`~Registry.add_lazy` time, or, for entry points,
when the name is looked up. A plugin that fails to import, or whose target is not a class of
the kind's base (:class:`~swarmpc.framework.core.protocols.MotionModel`, ``Obstacle``, ``Solver``),
is reported with a :class:`PluginWarning` and dropped from the registry.

Importing this module is light: it imports no plugin and none of casadi, fcl, numba,
matplotlib.

Examples
--------
>>> from swarmpc.framework import registry
>>> registry.solvers.names()  # doctest: +SKIP
['apcmpio', 'cmpio', 'ipopt', 'pio', 'pso']
>>> @registry.solvers.register()  # doctest: +SKIP
... class MySolver(Solver):
...     name = "mine"
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import importlib
import re
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping
from importlib import metadata as _metadata
from types import MappingProxyType
from typing import Any, TypeVar

from swarmpc.framework.core.errors import PluginError
from swarmpc.framework.core.protocols import MotionModel, Obstacle, Solver
from swarmpc.framework.core.schema import suggest

__all__ = [
    "BUILTINS",
    "PluginRecord",
    "PluginWarning",
    "Registry",
    "models",
    "obstacles",
    "solvers",
]

T = TypeVar("T", bound=type)

#: The one table of built-in plugins: entry-point group -> name -> ``"module:Class"``.
#: Must equal ``[project.entry-points]`` of swarmpc's pyproject.toml (checked by a test).
BUILTINS: Mapping[str, Mapping[str, str]] = MappingProxyType(
    {
        "swarmpc.models": MappingProxyType(
            {
                "semi_decoupled": "swarmpc.models.semi_decoupled:SemiDecoupledModel",
                "double_integrator": "swarmpc.models.double_integrator:DoubleIntegratorModel",
            }
        ),
        "swarmpc.obstacles": MappingProxyType(
            {
                "sphere": "swarmpc.obstacles.sphere:Sphere",
                "cylinder": "swarmpc.obstacles.cylinder:Cylinder",
                "hemisphere": "swarmpc.obstacles.hemisphere:Hemisphere",
                "box": "swarmpc.obstacles.box:Box",
                "wall": "swarmpc.obstacles.wall:Wall",
            }
        ),
        "swarmpc.solvers": MappingProxyType(
            {
                "pio": "swarmpc.solvers.pio_family:PIO",
                "cmpio": "swarmpc.solvers.pio_family:CMPIO",
                "apcmpio": "swarmpc.solvers.pio_family:APCMPIO",
                "pso": "swarmpc.solvers.pso:PSO",
                "ipopt": "swarmpc.solvers.ipopt:IpoptSolver",
                "apcmpio+ipopt": "swarmpc.solvers.hybrid:APCMPIOThenIpopt",
            }
        ),
    }
)

BUILTIN_ORIGIN = "builtin"
_TARGET_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class PluginWarning(UserWarning):
    """A plugin could not be loaded (import error, wrong type) and was skipped."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class PluginRecord:
    """One registry entry, for listings (``swarmpc plugins``).

    Attributes
    ----------
    name
        Registered name.
    target
        ``"module:Class"`` the name resolves to.
    origin
        Where the entry came from: ``"builtin"``, ``"entry point (dist 1.2)"``,
        ``"register() in module m"`` or the origin given to :meth:`Registry.add_lazy`.
    loaded
        The class has been imported.
    conflict
        When another origin claimed the same name for a different target: the error that a
        lookup of this name raises; else None.
    """

    name: str
    target: str
    origin: str
    loaded: bool
    conflict: str | None = None


@dataclasses.dataclass(kw_only=True)
class _Entry:
    name: str
    target: str
    origin: str
    obj: type | None = None


def _split_target(target: str) -> tuple[str, str]:
    module, _, attr = target.partition(":")
    return module.strip(), attr.strip()


def _clean_value(value: str) -> str:
    """Entry-point value without extras (``"mod:Cls [extra]"`` -> ``"mod:Cls"``)."""
    return value.split("[", 1)[0].strip()


def _target_of(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _being_defined(target: str, cls: type) -> bool:
    """``cls`` comes from the target's module, which has not bound the target name yet."""
    module_name, attr = _split_target(target)
    if cls.__module__ != module_name:
        return False
    module = sys.modules.get(module_name)
    return module is None or not hasattr(module, attr.split(".")[0])


def _distribution(ep: Any) -> tuple[str, str]:
    """``(name, version)`` of an entry point's distribution."""
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown distribution", ""
    try:
        name = dist.name or dist.metadata["Name"] or "unknown distribution"
    except Exception:  # broken metadata must not break discovery
        name = "unknown distribution"
    version = getattr(dist, "version", "") or ""
    return str(name), str(version)


class Registry:
    """Name -> plugin class registry of one plugin kind.

    Parameters
    ----------
    kind
        The word used in messages: ``"model"``, ``"obstacle"``, ``"solver"``.
    group
        Entry-point group, e.g. ``"swarmpc.solvers"``.
    base
        Base class every plugin of this kind subclasses.
    name_attr
        Class attribute holding the default registered name (``"name"``, or ``"kind"`` for
        obstacles).
    builtins
        Built-in name -> ``"module:Class"`` entries (origin ``"builtin"``).
    """

    def __init__(
        self,
        kind: str,
        group: str,
        base: type,
        name_attr: str = "name",
        builtins: Mapping[str, str] | None = None,
    ) -> None:
        self.kind = kind
        self.group = group
        self.base = base
        self.name_attr = name_attr
        self._builtins: Mapping[str, str] = MappingProxyType(dict(builtins or {}))
        self._lock = threading.RLock()
        self._init_state()

    # --- state --------------------------------------------------------------------------

    def _init_state(self) -> None:
        self._entries: dict[str, _Entry] = {
            n: _Entry(name=n, target=t, origin=BUILTIN_ORIGIN) for n, t in self._builtins.items()
        }
        self._conflicts: dict[str, str] = {}
        self._skipped: dict[str, str] = {}
        self._discovered = False

    def _reset_for_tests(self) -> None:
        """Forget everything but the built-ins; entry points are discovered again."""
        with self._lock:
            self._init_state()

    @contextlib.contextmanager
    def isolated(self) -> Iterator[Registry]:
        """Context manager: changes made inside (registrations, discovery) are undone on exit.

        Examples
        --------
        >>> with solvers.isolated():  # doctest: +SKIP
        ...     solvers.add_lazy("mine", "my_pkg.solver:Mine", origin="test")
        """
        with self._lock:
            saved = (
                {k: copy.copy(v) for k, v in self._entries.items()},
                dict(self._conflicts),
                dict(self._skipped),
                self._discovered,
            )
        try:
            yield self
        finally:
            with self._lock:
                self._entries, self._conflicts, self._skipped, self._discovered = saved

    def __repr__(self) -> str:
        return f"Registry(kind={self.kind!r}, group={self.group!r})"

    # --- adding entries -----------------------------------------------------------------

    def _duplicate_error(self, name: str, old: _Entry, target: str, origin: str) -> PluginError:
        return PluginError(
            f"{self.kind} name '{name}' is claimed twice: {old.target} ({old.origin}) and "
            f"{target} ({origin}); rename one of them"
        )

    def _check_name(self, name: Any, what: str) -> str:
        if not isinstance(name, str) or not name.strip():
            raise PluginError(
                f"{what}: a {self.kind} name must be a non-empty string, got {name!r}"
            )
        return name

    def register(self, name: str | type | None = None) -> Callable[[T], T]:
        """Class decorator registering a plugin class under ``name``.

        Parameters
        ----------
        name
            Registered name; defaults to the class attribute ``name`` (``kind`` for
            obstacles). ``@register`` without parentheses also works.

        Returns
        -------
        callable
            The decorator; it returns the class unchanged.

        Raises
        ------
        PluginError
            The class is not a subclass of the kind's base, has no usable name, or the name is
            already registered for a different target (the message names both origins).
        """
        if isinstance(name, type):  # used as @register without parentheses
            return self.register(None)(name)

        def decorator(cls: T) -> T:
            if not (isinstance(cls, type) and issubclass(cls, self.base)):
                raise PluginError(
                    f"register(): {cls!r} is not a subclass of {self.base.__name__}; "
                    f"a {self.kind} plugin must subclass "
                    f"{self.base.__module__}.{self.base.__name__}"
                )
            reg_name = name if name is not None else getattr(cls, self.name_attr, "")
            reg_name = self._check_name(
                reg_name,
                f"register() of {cls.__qualname__} (set the class attribute "
                f"'{self.name_attr}' or pass a name)",
            )
            target = _target_of(cls)
            origin = f"register() in module {cls.__module__}"
            with self._lock:
                old = self._entries.get(reg_name)
                if old is None:
                    self._entries[reg_name] = _Entry(
                        name=reg_name, target=target, origin=origin, obj=cls
                    )
                    self._skipped.pop(reg_name, None)
                elif old.obj is cls or (old.obj is None and old.target == target):
                    old.obj = cls
                elif old.obj is None and _being_defined(old.target, cls):
                    # the lazy entry's module registers the class before binding the target
                    # name (e.g. ``PIO = register("pio")(family_class(...))``)
                    old.obj = cls
                else:
                    raise self._duplicate_error(reg_name, old, target, origin)
            return cls

        return decorator

    def add_lazy(self, name: str, target: str, origin: str = "add_lazy()") -> None:
        """Register ``"module:Class"`` under ``name``; imported on the first :meth:`get`.

        Parameters
        ----------
        name
            Registered name.
        target
            ``"package.module:ClassName"``.
        origin
            Where the entry comes from, shown by ``swarmpc plugins`` and in errors.

        Raises
        ------
        PluginError
            ``target`` is malformed, or ``name`` is registered for a different target.
        """
        name = self._check_name(name, "add_lazy()")
        if not isinstance(target, str) or not _TARGET_RE.match(target.strip()):
            raise PluginError(
                f"add_lazy('{name}'): target must look like 'package.module:ClassName', "
                f"got {target!r}"
            )
        target = target.strip()
        with self._lock:
            old = self._entries.get(name)
            if old is None:
                self._entries[name] = _Entry(name=name, target=target, origin=origin)
                self._skipped.pop(name, None)
            elif old.target != target:
                raise self._duplicate_error(name, old, target, origin)

    # --- entry points -------------------------------------------------------------------

    def _ensure_discovered(self) -> None:
        if self._discovered:
            return
        with self._lock:
            if self._discovered:
                return
            self._discovered = True
            try:
                eps = list(_metadata.entry_points(group=self.group))
            except Exception as exc:  # broken metadata must not break swarmpc
                warnings.warn(
                    f"could not read the entry points of group '{self.group}': {exc}",
                    PluginWarning,
                    stacklevel=3,
                )
                return
            for ep in eps:
                self._add_entry_point(ep)

    def _add_entry_point(self, ep: Any) -> None:
        dist, version = _distribution(ep)
        origin = f"entry point ({dist} {version})".replace(" )", ")")
        name = getattr(ep, "name", None)
        value = _clean_value(str(getattr(ep, "value", "")))
        if not isinstance(name, str) or not name.strip() or not _TARGET_RE.match(value):
            warnings.warn(
                f"skipping {self.kind} plugin {name!r} of distribution '{dist}' "
                f"(group '{self.group}'): malformed entry point value {value!r}, expected "
                "'package.module:ClassName'",
                PluginWarning,
                stacklevel=4,
            )
            return
        old = self._entries.get(name)
        if old is None:
            self._entries[name] = _Entry(name=name, target=value, origin=origin)
        elif old.target == value:
            pass  # the same plugin seen twice (swarmpc's own entry points are the built-ins)
        elif name not in self._conflicts:
            self._conflicts[name] = str(self._duplicate_error(name, old, value, origin))

    # --- lookup -------------------------------------------------------------------------

    def _unknown(self, name: str) -> PluginError:
        known = self.names()
        msg = f"unknown {self.kind} '{name}'; known: {', '.join(known) or '(none)'}"
        if name in self._skipped:
            msg += f"; '{name}' was skipped because it failed to load: {self._skipped[name]}"
        else:
            msg += suggest(name, known, ignore_case=True)
        return PluginError(msg)

    def _broken(self, entry: _Entry, error: str, cause: BaseException | None) -> PluginError:
        msg = (
            f"{self.kind} plugin '{entry.name}' ({entry.target}, from {entry.origin}) is broken "
            f"and was skipped: {error}"
        )
        warnings.warn(msg, PluginWarning, stacklevel=3)
        with self._lock:
            self._entries.pop(entry.name, None)
            self._skipped[entry.name] = error
        err = PluginError(msg)
        err.__cause__ = cause
        return err

    def get(self, name: str) -> type:
        """The plugin class registered under ``name``, imported on first use and cached.

        Raises
        ------
        PluginError
            Unknown name (the message lists the known names and suggests a close one), a name
            claimed by two origins, or a plugin that fails to import or is not a subclass of
            the kind's base (also warned about with :class:`PluginWarning`; the entry is
            dropped).
        """
        self._ensure_discovered()
        with self._lock:
            if name in self._conflicts:
                raise PluginError(self._conflicts[name])
            entry = self._entries.get(name)
        if entry is None:
            raise self._unknown(name)
        if entry.obj is not None:
            return entry.obj
        module_name, attr = _split_target(entry.target)
        try:
            obj: Any = importlib.import_module(module_name)
            for part in attr.split("."):
                obj = getattr(obj, part)
        except Exception as exc:  # any failure of a plugin import is reported
            raise self._broken(entry, f"{type(exc).__name__}: {exc}", exc) from exc
        if not (isinstance(obj, type) and issubclass(obj, self.base)):
            raise self._broken(
                entry,
                f"{entry.target} is {obj!r}, not a subclass of "
                f"{self.base.__module__}.{self.base.__name__}",
                None,
            )
        with self._lock:
            entry.obj = obj
        return obj

    def names(self) -> list[str]:
        """Registered names, sorted (plugins not yet imported included; broken ones dropped)."""
        self._ensure_discovered()
        with self._lock:
            return sorted(self._entries)

    def entries(self) -> list[PluginRecord]:
        """One :class:`PluginRecord` per registered name, sorted by name; imports nothing."""
        self._ensure_discovered()
        with self._lock:
            return [
                PluginRecord(
                    name=e.name,
                    target=e.target,
                    origin=e.origin,
                    loaded=e.obj is not None,
                    conflict=self._conflicts.get(e.name),
                )
                for _, e in sorted(self._entries.items())
            ]

    def __contains__(self, name: object) -> bool:
        self._ensure_discovered()
        with self._lock:
            return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())


#: motion models (entry-point group ``swarmpc.models``)
models = Registry("model", "swarmpc.models", MotionModel, "name", BUILTINS["swarmpc.models"])
#: obstacle primitives (entry-point group ``swarmpc.obstacles``), named by their ``kind``
obstacles = Registry(
    "obstacle", "swarmpc.obstacles", Obstacle, "kind", BUILTINS["swarmpc.obstacles"]
)
#: solvers (entry-point group ``swarmpc.solvers``)
solvers = Registry("solver", "swarmpc.solvers", Solver, "name", BUILTINS["swarmpc.solvers"])

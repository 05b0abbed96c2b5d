"""The schema vocabulary: readers of configuration values, ranges, did-you-mean, key paths.

Every reader of user configuration checks its values with these functions: the scenario
files and ``--set`` (:mod:`swarmpc.framework.io.scenario`), the options of obstacles, motion
models and solvers, the course generators and the CLI options; plugins use them too (the
example plugins in ``examples/`` do). So a bad value always gets one kind of message, raised
as :class:`~swarmpc.framework.core.errors.ConfigurationError`: the key path
(``obstacles[2].radius_m``), what is allowed, what was given, and for a misspelt name the
closest allowed one (``unknown key (allowed: ...); did you mean 'radius_m'?``).

Three kinds of readers:

- values: :func:`float_value` (a number, finiteness, sign and a sanity bound),
  :func:`check_count` (an integer in a range), :func:`check_finite`, :func:`check_pair`,
  :func:`check_names` (entries of an allowed list);
- tables (``Mapping`` read from TOML): :func:`check_keys`, :func:`table_at`,
  :func:`tables_at`, :func:`read_number`, :func:`read_string`, :func:`number`,
  :func:`display_name`, and :class:`KeyTable` (``from_config`` / ``to_config`` of an
  obstacle dataclass from its :class:`Key` list);
- parameter dataclasses: :func:`make_params` (unknown keywords refused),
  :func:`set_field` (a normalised value set from ``__post_init__``), :func:`convert_typed`
  (a value checked against a field's type annotation).

Messages: :func:`type_name`, :func:`show`, :func:`describe_type`, :func:`one_line`,
:func:`join` (key paths), :func:`suggest` and :func:`unknown` (the did-you-mean hint).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, ClassVar, Literal, TypeVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError

_P = TypeVar("_P")


#: TOML names of the value types, in the order they are tested (a bool is an int)
_TYPE_NAMES = (
    (bool, "a boolean"),
    (int, "an integer"),
    (float, "a float"),
    (str, "a string"),
    (list, "an array"),
    (dict, "a table"),
)


def type_name(value: Any) -> str:
    """TOML name of a value's type, for messages."""
    for tp, text in _TYPE_NAMES:
        if isinstance(value, tp):
            return text
    return "a date/time" if hasattr(value, "isoformat") else type(value).__name__


def show(value: Any) -> str:
    """Short one-line rendering of a value, TOML-style for booleans and tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    text = repr(value).replace("\n", " ")
    return text if len(text) <= 60 else text[:57] + "..."


def suggest(word: Any, allowed: Iterable[str], *, ignore_case: bool = False) -> str:
    """The did-you-mean hint of a name that is not one of ``allowed``: ``"; did you mean
    'x'?"`` with the closest allowed name (:func:`difflib.get_close_matches`, cutoff 0.6), or
    ``""`` when none is close. ``ignore_case``: compare lower-cased (the hint keeps the
    allowed name's case)."""
    names = list(allowed)
    if ignore_case:
        lower = {n.lower(): n for n in names}
        close = difflib.get_close_matches(str(word).lower(), list(lower), n=1)
        close = [lower[c] for c in close]
    else:
        close = difflib.get_close_matches(str(word), names, n=1)
    return f"; did you mean '{close[0]}'?" if close else ""


def unknown(
    what: str, allowed: Sequence[str], given: Any, *, named: bool = False, listed: bool = True
) -> str:
    """The message of a name ``given`` that is not ``allowed``: ``"unknown <what> (allowed:
    a, b); did you mean 'a'?"``. ``named``: the name is quoted after ``what`` (when the key
    path does not already show it); ``listed=False``: without the list (a long one that the
    documentation holds)."""
    shown = f" {given!r}" if named else ""
    options = f" (allowed: {', '.join(allowed)})" if listed else ""
    return f"unknown {what}{shown}{options}{suggest(given, allowed)}"


def join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def one_line(text: str) -> str:
    """``text`` on one printable line: line breaks become spaces, other control characters
    (and the Unicode line / paragraph separators) are escaped."""
    text = " ".join(str(text).splitlines())
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def check_keys(
    table: Mapping[str, Any], allowed: Iterable[str], path: str, what: str = "key"
) -> None:
    """Refuse keys of ``table`` outside ``allowed`` (ConfigurationError with path
    ``path.key``, the allowed keys and a did-you-mean hint; a key that is not a string, which
    only a table built in Python can have, is refused with path ``path``)."""
    names = sorted(allowed) if isinstance(allowed, (set, frozenset)) else list(allowed)
    for key in table:
        if not isinstance(key, str):
            raise ConfigurationError(
                f"{what} names must be strings, got {show(key)} ({type_name(key)})", path or None
            )
        if key not in names:
            raise ConfigurationError(unknown(what, names, key), join(path, key))


def table_at(parent: Mapping[str, Any], key: str, path: str, *, required: bool) -> dict | None:
    """``parent[key]`` as a table, or None when absent and not required."""
    if key not in parent:
        if required:
            raise ConfigurationError("missing required table", join(path, key))
        return None
    value = parent[key]
    if not isinstance(value, dict):
        raise ConfigurationError(
            f"must be a table, got {show(value)} ({type_name(value)})", join(path, key)
        )
    return value


def tables_at(
    parent: Mapping[str, Any], key: str, path: str, *, required: bool, header: str
) -> list[dict]:
    """``parent[key]`` as an array of tables (``[[header]]``)."""
    if key not in parent:
        if required:
            raise ConfigurationError(
                f"missing required array of tables (add at least one [[{header}]])",
                join(path, key),
            )
        return []
    value = parent[key]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigurationError(
            f"must be an array of tables ([[{header}]]), got {show(value)} ({type_name(value)})",
            join(path, key),
        )
    return value


def float_value(
    value: Any, path: str, *, allow_inf: bool = False, cond: str = "", bound: float | None = None
) -> float:
    """A TOML number as a float: not a boolean, not NaN, infinite only when allowed, and
    ``|value| <= bound`` when a (sanity) bound is given."""
    allowed = "a finite number" + (" or inf" if allow_inf else "") + (f" {cond}" if cond else "")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigurationError(f"must be {allowed}, got {show(value)} ({type_name(value)})", path)
    x = float(value)
    if math.isnan(x):
        raise ConfigurationError(f"must be {allowed}, got nan (NaN is not allowed)", path)
    if math.isinf(x) and not (allow_inf and x > 0):
        raise ConfigurationError(f"must be {allowed}, got {show(x)}", path)
    if cond == "> 0" and not x > 0:
        raise ConfigurationError(f"must be > 0, got {show(x)}", path)
    if cond == ">= 0" and not x >= 0:
        raise ConfigurationError(f"must be >= 0, got {show(x)}", path)
    if bound is not None and not abs(x) <= bound:
        raise ConfigurationError(
            f"must be within +-{bound:g} (a sanity bound), got {show(x)}", path
        )
    return x


#: the ``default`` of :func:`read_number` / :func:`read_string` meaning "required"
MISSING: Any = object()


def read_number(
    table: Mapping[str, Any],
    key: str,
    path: str,
    *,
    cond: str = "",
    default: Any = MISSING,
    bound: float | None = None,
) -> float:
    """Required (or defaulted) finite float ``table[key]`` (``|value| <= bound`` if given)."""
    if key not in table:
        if default is MISSING:
            raise ConfigurationError("missing required key (a number)", join(path, key))
        return float(default)
    return float_value(table[key], join(path, key), cond=cond, bound=bound)


def read_string(
    table: Mapping[str, Any], key: str, path: str, *, default: Any = MISSING, nonempty: bool = True
) -> str:
    """Required (or defaulted) string ``table[key]``."""
    if key not in table:
        if default is MISSING:
            raise ConfigurationError("missing required key (a string)", join(path, key))
        return str(default)
    value = table[key]
    if not isinstance(value, str) or (nonempty and not value.strip()):
        what = "a non-empty string" if nonempty else "a string"
        raise ConfigurationError(
            f"must be {what}, got {show(value)} ({type_name(value)})", join(path, key)
        )
    return value


def set_field(obj: Any, name: str, value: Any) -> None:
    """Set ``name`` on a frozen dataclass from its ``__post_init__`` (normalised values)."""
    object.__setattr__(obj, name, value)


def _range(lo: float | None, hi: float | None, strict_lo: bool) -> str:
    if lo is not None and hi is not None:
        return f" in {'(' if strict_lo else '['}{lo:g}, {hi:g}]"
    if lo is not None:
        return f" {'>' if strict_lo else '>='} {lo:g}"
    return "" if hi is None else f" <= {hi:g}"


def check_number(
    value: Any,
    path: str | None,
    *,
    lo: float | None = None,
    hi: float | None = None,
    strict_lo: bool = False,
    allow_inf: bool = False,
    why: str | None = None,
) -> float:
    """``value`` as a float: a number (not a boolean, not NaN), finite unless ``allow_inf``
    (+inf only), within ``[lo, hi]`` (``(lo, hi]`` when ``strict_lo``; either bound may be
    None).

    Raises
    ------
    ConfigurationError
        Path ``path``: ``"must be a finite number >= 0 (why), got -1"`` (``"a number"`` when
        ``allow_inf``; ``why`` explains the bound, e.g. ``"R^p"`` or ``"inf: no cap"``).
    """
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))
    if ok:
        x = float(value)
        ok = not math.isnan(x) and (math.isfinite(x) or (allow_inf and x > 0))
        ok = ok and (lo is None or (x > lo if strict_lo else x >= lo))
        ok = ok and (hi is None or x <= hi)
    if not ok:
        what = ("a number" if allow_inf else "a finite number") + _range(lo, hi, strict_lo)
        if why:
            what += f" ({why})"
        raise ConfigurationError(f"must be {what}, got {value!r}", path)
    return float(value)


def check_integer(
    value: Any, path: str | None, lo: int, hi: int | None = None, *, why: str | None = None
) -> int:
    """``value`` as an int (not a boolean) ``>= lo`` (and ``<= hi`` when given).

    Raises
    ------
    ConfigurationError
        Path ``path``: ``"must be an integer >= 1, got 0"`` / ``"must be an integer in [0,
        64] (why), got 65"``.
    """
    ok = not isinstance(value, bool) and isinstance(value, (int, np.integer))
    if not (ok and lo <= value and (hi is None or value <= hi)):
        what = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
        if why:
            what += f" ({why})"
        raise ConfigurationError(f"must be {what}, got {value!r}", path)
    return int(value)


def check_choice(value: Any, path: str | None, allowed: Sequence[Any]) -> Any:
    """``value`` when it is one of ``allowed`` (same type: ``1`` is not ``True``).

    Raises
    ------
    ConfigurationError
        Path ``path``: ``"must be one of 'a', 'b', got 'c'; did you mean 'a'?"``.
    """
    if value not in allowed or type(value) not in {type(a) for a in allowed}:
        hint = suggest(value, [str(a) for a in allowed]) if isinstance(value, str) else ""
        raise ConfigurationError(
            f"must be one of {', '.join(repr(a) for a in allowed)}, got {show(value)}{hint}", path
        )
    return value


def check_flag(value: Any, path: str | None) -> bool:
    """``value`` when it is a boolean (ConfigurationError with path ``path``: ``"must be true
    or false, got 1 (an integer)"``)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigurationError(
            f"must be true or false, got {show(value)} ({type_name(value)})", path
        )
    return bool(value)


def check_finite(
    obj: Any, name: str, lo: float | None = None, strict: bool = False, why: str | None = None
) -> float:
    """``obj.name`` as a float, finite and ``>= lo`` (``> lo`` when ``strict``):
    :func:`check_number` on an attribute, with path ``name``."""
    return check_number(getattr(obj, name), name, lo=lo, strict_lo=strict, why=why)


def check_pair(obj: Any, name: str, lo: float, hi: float, strict_lo: bool = False) -> tuple:
    """``obj.name`` as a finite ``(low, high)`` with ``lo <= low <= high <= hi``.

    Raises
    ------
    ConfigurationError
        Path ``name``, naming the allowed range.
    """
    v = getattr(obj, name)
    rng = f"({lo:g} < low" if strict_lo else f"({lo:g} <= low"
    rng += " <= high)" if math.isinf(hi) else f" <= high <= {hi:g})"
    try:
        a, b = (float(x) for x in v)
        ok = all(not isinstance(x, bool) for x in v)
    except (TypeError, ValueError):
        ok = False
    if ok:
        ok = (a > lo if strict_lo else a >= lo) and a <= b <= hi and math.isfinite(b)
    if not ok:
        raise ConfigurationError(f"must be a pair (low, high) {rng}, got {v!r}", name)
    return (a, b)


def check_names(obj: Any, name: str, allowed: Sequence[str]) -> tuple[str, ...]:
    """``obj.name`` (a name or a sequence of names) as a tuple of entries of ``allowed``.

    Raises
    ------
    ConfigurationError
        Path ``name``: empty, or an unknown entry (with the allowed ones and a suggestion).
    """
    v = getattr(obj, name)
    items = (v,) if isinstance(v, str) else tuple(v)
    if not items:
        raise ConfigurationError(f"must name at least one of {', '.join(allowed)}", name)
    for item in items:
        if item not in allowed:
            raise ConfigurationError(unknown("entry", allowed, item, named=True), name)
    return items


def check_count(value: Any, name: str, lo: int, hi: int, hi_text: str | None = None) -> int:
    """``value`` as an integer in ``[lo, hi]`` (:func:`check_integer`; ``hi_text``: how the
    message writes ``hi``, e.g. ``"2**63 - 1"``)."""
    if hi_text is None:
        return check_integer(value, name, lo, hi)
    try:
        return check_integer(value, name, lo, hi)
    except ConfigurationError:
        raise ConfigurationError(
            f"must be an integer in [{lo}, {hi_text}], got {value!r}", name
        ) from None


def make_params(cls: type[_P], params: Mapping[str, Any], what: str = "generator") -> _P:
    """``cls(**params)`` after refusing keys that are not fields of the dataclass ``cls``.

    Raises
    ------
    ConfigurationError
        Path: the unknown key, with a did-you-mean suggestion; or the field's own check.
    """
    fields = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    for key in params:
        if key not in fields:
            raise ConfigurationError(unknown(f"{what} parameter", fields, key, listed=False), key)
    return cls(**params)


def number(
    table: Mapping[str, Any],
    key: str,
    path: str,
    *,
    positive: bool = False,
    allow_inf: bool = False,
    default: float | None = None,
) -> float:
    """``table[key]`` as a float (:func:`float_value`: finite, or +inf when ``allow_inf``;
    ``> 0`` when ``positive``), or ``default`` when the key is absent and a default is given
    (ConfigurationError with path ``path.key`` otherwise)."""
    if key not in table:
        if default is not None:
            return default
        raise ConfigurationError("missing required key", join(path, key))
    return float_value(
        table[key], join(path, key), allow_inf=allow_inf, cond="> 0" if positive else ""
    )


def display_name(table: Mapping[str, Any], path: str, default: str) -> str:
    """The obstacle's display name."""
    v = table.get("name", default)
    if not isinstance(v, str) or not v.strip():
        raise ConfigurationError(f"must be a non-empty string, got {v!r}", f"{path}.name")
    return v


@dataclasses.dataclass(frozen=True)
class Key:
    """One number of an obstacle's ``[[obstacles]]`` table: TOML ``key`` -> dataclass
    ``field``, with :func:`number`'s checks."""

    key: str
    field: str
    positive: bool = False
    allow_inf: bool = False
    default: float | None = None


class KeyTable:
    """Mixin of an obstacle dataclass: ``from_config`` / ``to_config`` from ``CONFIG_KEYS``
    (plus ``kind`` and ``name``, whose default is the kind), keys checked in that order."""

    CONFIG_KEYS: ClassVar[tuple[Key, ...]] = ()

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Any:
        check_keys(table, ["kind", "name", *(k.key for k in cls.CONFIG_KEYS)], path)
        return cls(
            name=display_name(table, path, cls.kind),  # type: ignore[attr-defined]
            **{
                k.field: number(
                    table,
                    k.key,
                    path,
                    positive=k.positive,
                    allow_inf=k.allow_inf,
                    default=k.default,
                )
                for k in cls.CONFIG_KEYS
            },
        )

    def to_config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "name": self.name}  # type: ignore[attr-defined]
        out.update({k.key: getattr(self, k.field) for k in self.CONFIG_KEYS})
        return out


def describe_type(tp: Any) -> str:
    """What a value of the type annotation ``tp`` must look like in TOML (for messages)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a finite number"
    if tp is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array, each element {describe_type(args[0])}"
        return f"an array of {len(args)} elements, each {describe_type(args[0])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args if a is not type(None))
    return getattr(tp, "__name__", str(tp))


def convert_typed(value: Any, tp: Any, path: str) -> Any:
    """Check ``value`` (from TOML) against the type annotation ``tp`` and convert it.

    Knows bool, int, float (via :func:`float_value`), str, ``Literal``, tuples (fixed length or
    ``tuple[T, ...]``) and unions (``T | None``); a value of another annotation is returned as it
    is, for the dataclass it fills to validate. Used for the ``[mpc]`` fields of
    :class:`~swarmpc.framework.core.settings.MPCSettings`.
    """
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    def wrong() -> ConfigurationError:
        return ConfigurationError(
            f"must be {describe_type(tp)}, got {show(value)} ({type_name(value)})", path
        )

    if tp is bool:
        if not isinstance(value, bool):
            raise wrong()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong()
        return value
    if tp is float:
        return float_value(value, path)
    if tp is str:
        if not isinstance(value, str):
            raise wrong()
        return value
    if origin is Literal:
        return check_choice(value, path, args)
    if origin is tuple:
        if not isinstance(value, list):
            raise wrong()
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert_typed(v, args[0], f"{path}[{j}]") for j, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigurationError(
                f"must be {describe_type(tp)}, got {len(value)} elements: {show(value)}", path
            )
        return tuple(
            convert_typed(v, a, f"{path}[{j}]")
            for j, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return convert_typed(value, inner[0], path)
        for a in inner:
            try:
                return convert_typed(value, a, path)
            except ConfigurationError:
                continue
        raise wrong()
    return value  # an annotation this parser does not know: MPCSettings validates it

"""Parsing helpers shared by the obstacle primitives' ``from_config`` / ``to_config``."""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping
from typing import Any, ClassVar

from swarmpc.framework.core.errors import ConfigurationError


def check_keys(table: Mapping[str, Any], allowed: set[str], path: str) -> None:
    """Reject unknown keys with a did-you-mean suggestion."""
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConfigurationError(
                f"unknown key (allowed: {', '.join(sorted(allowed))}){hint}", f"{path}.{key}"
            )


def number(
    table: Mapping[str, Any],
    key: str,
    path: str,
    *,
    positive: bool = False,
    allow_inf: bool = False,
    default: float | None = None,
) -> float:
    """A finite (or +inf when ``allow_inf``) float from ``table[key]`` or a ConfigurationError."""
    if key not in table:
        if default is not None:
            return default
        raise ConfigurationError("missing required key", f"{path}.{key}")
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigurationError(f"must be a number, got {v!r}", f"{path}.{key}")
    v = float(v)
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        allowed = "a finite number or inf" if allow_inf else "a finite number"
        raise ConfigurationError(f"must be {allowed}, got {v!r}", f"{path}.{key}")
    if positive and not v > 0:
        raise ConfigurationError(f"must be > 0, got {v!r}", f"{path}.{key}")
    return v


def name(table: Mapping[str, Any], path: str, default: str) -> str:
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
        check_keys(table, {"kind", "name", *(k.key for k in cls.CONFIG_KEYS)}, path)
        return cls(
            name=name(table, path, cls.kind),  # type: ignore[attr-defined]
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

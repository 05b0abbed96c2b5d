"""The ``--set`` language: ``"dotted.key[i].name=value"`` overrides of a scenario's TOML table.

A key is dotted names with optional ``[index]`` into arrays of tables
(``obstacles[2].radius_m``); the value is parsed as a TOML value, or taken as a bare string when
that fails (``solver.name=ipopt``). Missing tables are created; array indices must exist. An
error caused by an override names ``--set`` as its source
(:func:`swarmpc.framework.io.scenario.load_scenario`).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Sequence
from typing import Any

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import join, one_line

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "OVERRIDE_SOURCE",
    "apply_override",
    "apply_overrides",
    "blame_override",
    "parse_override",
]

#: the source named by an error that an override caused
OVERRIDE_SOURCE = "--set"

_SEGMENT_RE = re.compile(r"^([A-Za-z0-9_-]+)((?:\[\d+\])*)$")


def parse_override(text: str) -> tuple[str, list[str | int], Any]:
    """``"a.b[2].c=value"`` -> (key as typed, tokens, TOML value)."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigurationError(
            f"override must look like KEY=VALUE (e.g. mpc.horizon_short=3), got {text!r}",
            None,
            OVERRIDE_SOURCE,
        )
    key, _, value_text = text.partition("=")
    key = key.strip()
    tokens: list[str | int] = []
    for part in key.split("."):
        m = _SEGMENT_RE.match(part.strip())
        if not m:
            raise ConfigurationError(
                "bad override key: expected dotted names with optional [index], e.g. "
                "obstacles[2].radius_m",
                key or "(empty)",
                OVERRIDE_SOURCE,
            )
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    value_text = value_text.strip()
    if not value_text:
        raise ConfigurationError("override has an empty value", key, OVERRIDE_SOURCE)
    try:
        doc = tomllib.loads(f"v = {value_text}")
    except tomllib.TOMLDecodeError:
        doc = {}
    # a bare string (solver.name=ipopt), or text that is more than one TOML value
    value = doc["v"] if list(doc) == ["v"] else value_text
    return key, tokens, value


def apply_override(raw: dict[str, Any], key: str, tokens: list[str | int], value: Any) -> None:
    """Set ``raw[tokens...] = value``, creating missing tables; arrays must already exist."""
    node: Any = raw
    walked = ""
    for j, tok in enumerate(tokens):
        last = j == len(tokens) - 1
        if isinstance(tok, int):
            if not isinstance(node, list):
                raise ConfigurationError(
                    f"bad override key: {walked} is not an array, cannot index it",
                    key,
                    OVERRIDE_SOURCE,
                )
            if tok >= len(node):
                raise ConfigurationError(
                    f"bad override key: index {tok} is out of range ({walked} has "
                    f"{len(node)} entries)",
                    key,
                    OVERRIDE_SOURCE,
                )
            walked = f"{walked}[{tok}]"
            if last:
                node[tok] = value
            else:
                node = node[tok]
            continue
        if not isinstance(node, dict):
            raise ConfigurationError(
                f"bad override key: {walked} is not a table, cannot set '{tok}' in it",
                key,
                OVERRIDE_SOURCE,
            )
        walked = join(walked, tok)
        if last:
            node[tok] = value
        elif tok not in node:
            if isinstance(tokens[j + 1], int):
                raise ConfigurationError(
                    f"bad override key: there is no array {walked} to index",
                    key,
                    OVERRIDE_SOURCE,
                )
            node[tok] = {}
            node = node[tok]
        else:
            node = node[tok]


def blame_override(exc: ConfigurationError, keys: Sequence[str]) -> bool:
    """Is the error about an overridden key, inside one, or about a table an override made
    (``--set nosuch.key=1`` -> ``nosuch: unknown section``)?"""
    path = exc.path or ""
    return bool(path) and any(
        path == k or path.startswith((k + ".", k + "[")) or k.startswith((path + ".", path + "["))
        for k in keys
    )


def apply_overrides(raw: dict[str, Any], overrides: Sequence[str] | str) -> list[str]:
    """Apply the ``"dotted.key=value"`` ``overrides`` to ``raw`` in place, in order; returns
    the keys set (spaces removed), for :func:`blame_override`.

    Raises
    ------
    ConfigurationError
        A malformed override (one line, naming ``--set`` as its source).
    """
    if isinstance(overrides, str):
        overrides = [overrides]
    keys = []
    for item in overrides:
        try:
            key, tokens, value = parse_override(item)
            apply_override(raw, key, tokens, value)
        except ConfigurationError as exc:
            path = one_line(exc.path) if exc.path else None
            raise ConfigurationError(one_line(exc.reason), path, exc.source) from None
        keys.append(key.replace(" ", ""))
    return keys

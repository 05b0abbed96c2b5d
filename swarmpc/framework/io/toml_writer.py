"""A TOML writer for TOML-shaped tables in the layout of the shipped scenarios: a section per
table, ``[[uavs]]`` per entry, matrices one row a line, scalars as ``tomli_w`` writes them
(``inf`` for infinite heights)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from swarmpc.framework.core.schema import join

__all__ = ["table_to_toml"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_scalar(key)


def _toml_scalar(value: Any) -> str:
    import tomli_w  # deferred: tomli_w (only writing TOML needs it)

    return tomli_w.dumps({"v": value})[len("v = ") :].rstrip("\n")


def _toml_inline(value: Any) -> str:
    """A value on one line: arrays and tables inline, scalars as tomli_w writes them."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_inline(v) for v in value) + "]"
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = ", ".join(f"{_toml_key(k)} = {_toml_inline(v)}" for k, v in value.items())
        return "{ " + items + " }"
    return _toml_scalar(value)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _emit(lines: list[str], header: str, table: Mapping[str, Any], array: bool = False) -> None:
    """Append ``table`` under ``[header]`` (``[[header]]`` when ``array``): scalars first."""
    plain = [(k, v) for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)]
    nested = [(k, v) for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)]
    if header and (array or plain or not nested):
        if lines:
            lines.append("")
        lines.append(f"[[{header}]]" if array else f"[{header}]")
    for k, v in plain:
        if isinstance(v, list) and v and all(isinstance(e, list) for e in v):
            rows = "".join(f"  {_toml_inline(e)},\n" for e in v)  # a matrix: one row a line
            lines.append(f"{_toml_key(k)} = [\n{rows}]")
        else:
            lines.append(f"{_toml_key(k)} = {_toml_inline(v)}")
    for k, v in nested:  # file order; only the plain keys must precede the sub-tables
        sub = join(header, _toml_key(k))
        if isinstance(v, dict):
            _emit(lines, sub, v)
        else:
            for item in v:
                _emit(lines, sub, item, array=True)


def table_to_toml(table: Mapping[str, Any], comment: str = "") -> str:
    """TOML text of a TOML-shaped table in the layout of the shipped scenarios (a section
    per table, ``[[uavs]]`` per entry, matrices one row a line), after the ``comment``
    lines (already ``#``-prefixed)."""
    lines = comment.splitlines()
    _emit(lines, "", table)
    return "\n".join(lines) + "\n"

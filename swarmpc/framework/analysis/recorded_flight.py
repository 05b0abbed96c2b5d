"""``trajectory.csv`` read back into arrays, strictly: every cell a finite number, every UAV
at every sample, a control on every step (what ``swarmpc verify`` certifies)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.results import read_table
from swarmpc.framework.core.errors import ConfigurationError


@dataclasses.dataclass(frozen=True)
class RecordedFlight:
    """A recorded flight in array form (UAVs in the scenario's order).

    Attributes
    ----------
    times
        t_k = k tau (s), shape (K + 1,).
    states
        X(k) in the model's state order, shape (K + 1, n_uav, n_x).
    controls
        U(k) applied on [t_k, t_k+1), shape (K, n_uav, n_u).
    """

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray

    @property
    def steps(self) -> int:
        """Number of recorded steps K."""
        return self.controls.shape[0]


def _cell_number(text: str, column: str, row: int, path: Path) -> float:
    """A finite float from a CSV cell, or ConfigurationError naming file, row and column."""
    where = f"row {row}"
    if text == "":
        raise ConfigurationError(f"column {column}: empty cell", where, str(path))
    try:
        value = float(text)
    except ValueError:
        raise ConfigurationError(
            f"column {column}: not a number: {text!r}", where, str(path)
        ) from None
    if not math.isfinite(value):
        raise ConfigurationError(f"column {column}: must be finite, got {text}", where, str(path))
    return value


def _csv_rows(path: Path, required: Sequence[str]) -> tuple[dict[str, int], list[tuple[int, list]]]:
    """Header index of the ``required`` columns and the non-blank rows with their line
    (:func:`~swarmpc.framework.analysis.results.read_table`)."""
    header, rows = read_table(path, required)
    return {c: header.index(c) for c in required}, rows


_Entries = dict[tuple[int, int], tuple[int, list[float], list[float] | None]]


def _cell(row: list[str], index: dict[str, int], column: str) -> str:
    return row[index[column]] if index[column] < len(row) else ""


def _trajectory_entries(path: Path, scenario: Any) -> _Entries:
    """(k, UAV slot) -> (file line, state, control or None) of every row of the CSV."""
    model, dt = scenario.model, scenario.dt
    names = tuple(scenario.uav_names)
    slot = {n: i for i, n in enumerate(names)}
    scols, ucols = tuple(model.state_names), tuple(model.control_names)
    index, rows = _csv_rows(path, ("t", "uav", *scols, *ucols))
    entries: _Entries = {}
    for line, row in rows:
        where = f"row {line}"
        name = _cell(row, index, "uav")
        if name not in slot:
            raise ConfigurationError(
                f"column uav: unknown UAV {name!r}; scenario.toml has {', '.join(names)}",
                where,
                str(path),
            )
        t = _cell_number(_cell(row, index, "t"), "t", line, path)
        k = round(t / dt)
        if k < 0 or abs(t - k * dt) > 1e-9 * max(1.0, abs(t)):
            raise ConfigurationError(
                f"column t: {t!r} is not a sample time k * dt (dt = {dt} s)", where, str(path)
            )
        if (k, slot[name]) in entries:
            first = entries[(k, slot[name])][0]
            raise ConfigurationError(
                f"duplicate sample t = {t} s of {name} (also on row {first})", where, str(path)
            )
        x = [_cell_number(_cell(row, index, c), c, line, path) for c in scols]
        ucells = [_cell(row, index, c) for c in ucols]
        u = None
        if any(ucells):
            u = [_cell_number(v, c, line, path) for v, c in zip(ucells, ucols, strict=True)]
        entries[(k, slot[name])] = (line, x, u)
    if not entries:
        raise ConfigurationError("no rows", source=str(path))
    return entries


def read_trajectory(path: str | os.PathLike[str], scenario: Any) -> RecordedFlight:
    """Read ``trajectory.csv`` into arrays for ``scenario`` (its UAVs, model and tau).

    Raises
    ------
    ConfigurationError
        Missing column, non-numeric or non-finite cell, unknown UAV, a time that is not a
        sample k tau, a duplicate or missing sample, or an empty control before the last
        sample; the message names the file and the row (file line) and column.
    """
    path = Path(path)
    entries = _trajectory_entries(path, scenario)
    names, dt = tuple(scenario.uav_names), scenario.dt
    ucols = tuple(scenario.model.control_names)
    K = max(k for k, _ in entries)
    X = np.empty((K + 1, len(names), scenario.model.n_x))
    U = np.empty((K, len(names), len(ucols)))
    for k in range(K + 1):
        for i, name in enumerate(names):
            if (k, i) not in entries:
                raise ConfigurationError(
                    f"no row for {name} at t = {k * dt:g} s (every UAV needs samples 0..{K})",
                    source=str(path),
                )
            line, x, u = entries[(k, i)]
            X[k, i] = x
            if k == K:
                continue
            if u is None:
                raise ConfigurationError(
                    f"columns {', '.join(ucols)}: empty control of {name} "
                    "(only the last sample has none)",
                    f"row {line}",
                    str(path),
                )
            U[k, i] = u
    return RecordedFlight(times=dt * np.arange(K + 1), states=X, controls=U)

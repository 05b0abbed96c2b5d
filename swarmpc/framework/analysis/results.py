"""Result directory of a run: trajectory.csv, leader.csv, summary.json, scenario.toml.

This module owns the directory: :func:`write_results` writes it (columns from the model's
state and control names, :mod:`swarmpc.framework.analysis.columns`), and the readers below are what
the figures, ``swarmpc verify``, the animation and the validation read it with
(:func:`result_directory`, :func:`read_table`, :func:`read_columns`, :func:`read_summary`,
:func:`read_scenario`, :func:`read_scenario_table`). Drawing the figures is the caller's
next step (``swarmpc run``: write, then :func:`swarmpc.framework.analysis.figures.draw_figures`).

Every file is written atomically (temporary file, then ``os.replace``), so an interrupted run
leaves either the previous or the complete new file, never half of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.columns import (  # noqa: F401  (TRAJECTORY_COLUMNS: public here too)
    LEADER_COLUMNS,
    TRAJECTORY_COLUMNS,
    state_column_order,
    trajectory_columns,
)
from swarmpc.framework.analysis.metrics import run_metrics
from swarmpc.framework.control.simulator import RunResult
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import Scenario, dump_scenario, load_scenario, toml_table


def atomic_write(path: Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    if isinstance(data, bytes):
        with open(tmp, "wb") as fh:
            fh.write(data)
    else:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(data)
    os.replace(tmp, path)


def _fmt(v: float) -> str:
    return repr(float(v))


def trajectory_csv(run: RunResult) -> str:
    """The long-format trajectory table (one row per UAV per sample k = 0..K)."""
    sc = run.scenario
    names = sc.uav_names
    K = run.steps_done
    order = list(state_column_order(sc.model))
    n_u = sc.model.n_u
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(trajectory_columns(sc.model))
    for k in range(K + 1):
        for i, name in enumerate(names):
            x = run.states[k, i]
            r = run.reference[k, i]
            row = [_fmt(run.times[k]), name, *(_fmt(v) for v in x[order])]
            if k < K:
                row += [_fmt(u) for u in run.controls[k, i]]
            else:
                row += [""] * n_u
            row += [_fmt(r[0]), _fmt(r[1]), _fmt(r[2]), _fmt(r[3])]
            if k < K:
                fb = run.fallback[k][i]
                status = run.status[k][i] if fb is None else f"{run.status[k][i]}:{fb}"
                row += [
                    str(int(run.horizon[k, i])),
                    str(int(run.priority[k, i])),
                    run.solver_name,
                    status,
                    (run.safety[k][i] or "") if k < len(run.safety) else "",
                    _fmt(run.cost[k, i]),
                    _fmt(run.violation[k, i]),
                    _fmt(run.solve_time[k, i]),
                ]
            else:
                row += [""] * 8
            w.writerow(row)
    return buf.getvalue()


def leader_csv(run: RunResult) -> str:
    """Virtual leader table ``t, x, y, z, v, psi, lambda``."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(LEADER_COLUMNS)
    for k in range(run.steps_done + 1):
        s = run.leader[k]
        w.writerow([_fmt(run.times[k]), *(_fmt(v) for v in (s[0], s[1], s[4], s[2], s[3], s[5]))])
    return buf.getvalue()


def versions() -> dict[str, str]:
    """Versions of swarmpc and its dependencies (for reproducibility)."""
    out = {"python": platform.python_version()}
    for pkg in ("swarmpc", "numpy", "scipy", "numba", "casadi", "python-fcl", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def json_ready(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers, tuples as lists, non-finite floats as None."""
    if isinstance(obj, dict):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_results(run: RunResult, directory: str | os.PathLike) -> Path:
    """Write the result directory of ``run`` and return its path.

    ``summary.json`` holds the run's identification (scenario, solver, seed, n_uav, steps,
    interrupted), :func:`swarmpc.framework.analysis.metrics.run_metrics` (the safety figures and the
    ``certificate`` that ``swarmpc verify`` recomputes from the directory, then formation,
    horizon, solve-time, status and fallback figures), the wall times (s) and the versions.
    The figures are drawn from the written directory by the caller
    (:func:`swarmpc.framework.analysis.figures.draw_figures`).
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "scenario.toml", dump_scenario(run.scenario))
    atomic_write(out / "trajectory.csv", trajectory_csv(run))
    atomic_write(out / "leader.csv", leader_csv(run))
    summary = {
        "scenario": run.scenario.name,
        "solver": run.solver_name,
        "seed": run.seed,
        "n_uav": run.scenario.n_uav,
        "steps": run.steps_done,
        "interrupted": run.interrupted,
        **run_metrics(run).to_dict(),
        "wall_time_s": run.wall_time,
        "first_step_s": run.first_step_time,
        "versions": versions(),
    }
    atomic_write(out / "summary.json", json.dumps(json_ready(summary), indent=2) + "\n")
    return out


# --------------------------------------------------------------------------- reading


def result_directory(
    directory: str | os.PathLike, required: Sequence[str] = ("scenario.toml", "trajectory.csv")
) -> Path:
    """``directory`` as a Path once it is a directory holding every ``required`` file.

    Raises
    ------
    ConfigurationError
        No such directory, not a directory, or a required file missing (the message names
        the directory and the file).
    """
    d = Path(directory)
    if not d.exists():
        raise ConfigurationError("no such directory", source=str(d))
    if not d.is_dir():
        raise ConfigurationError("not a directory", source=str(d))
    for name in required:
        if not (d / name).is_file():
            raise ConfigurationError(
                f"not a result directory (no {name}; write one with swarmpc run)", source=str(d)
            )
    return d


def read_table(
    path: str | os.PathLike, required: Sequence[str] = ()
) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the non-blank rows of a CSV file of a result directory.

    Returns
    -------
    header : list of str
        The column names (stripped).
    rows : list of (int, list of str)
        Per non-blank row its file line (for error messages) and its stripped cells.

    Raises
    ------
    ConfigurationError
        A missing file, an empty file, or a ``required`` column that is absent (the message
        names the file and the columns).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError("missing result file", source=str(path))
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = [h.strip() for h in next(reader, [])]
        if not header:
            raise ConfigurationError("empty file (no header)", source=str(path))
        absent = [c for c in required if c not in header]
        if absent:
            raise ConfigurationError(f"missing column(s) {', '.join(absent)}", source=str(path))
        rows = [(reader.line_num, [c.strip() for c in r]) for r in reader if r]
    return header, rows


def read_columns(path: str | os.PathLike, required: Sequence[str] = ()) -> dict[str, list[str]]:
    """The columns of a CSV file as lists of cells (``""`` where a row is short); see
    :func:`read_table` for the checks."""
    header, rows = read_table(path, required)
    return {c: [r[i] if i < len(r) else "" for _, r in rows] for i, c in enumerate(header)}


def read_summary(directory: str | os.PathLike) -> dict[str, Any] | None:
    """``summary.json`` of a result directory as a dict; None when the file is absent.

    Raises
    ------
    ConfigurationError
        The file cannot be read, is not JSON, or is not a JSON object.
    """
    path = Path(directory) / "summary.json"
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigurationError(f"unreadable: {exc}", source=str(path)) from None
    if not isinstance(doc, dict):
        raise ConfigurationError("not a JSON object", source=str(path))
    return doc


def read_scenario(directory: str | os.PathLike) -> Scenario:
    """The resolved ``scenario.toml`` of a result directory, validated and built
    (:func:`swarmpc.framework.io.scenario.load_scenario`: the same model, obstacles and
    settings as the run)."""
    return load_scenario(Path(directory) / "scenario.toml")


def read_scenario_table(directory: str | os.PathLike) -> dict[str, Any]:
    """The raw TOML table of ``scenario.toml`` (not validated: what a reader that must draw
    any finished run, e.g. one of a plugin obstacle that is not installed, takes from it).

    Raises
    ------
    ConfigurationError
        A missing file or invalid TOML.
    """
    path = Path(directory) / "scenario.toml"
    if not path.is_file():
        raise ConfigurationError("missing result file", source=str(path))
    return toml_table(path.read_text(encoding="utf-8"), str(path))

"""Result directory of a run: trajectory.csv, leader.csv, summary.json, scenario.toml.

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
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.columns import (  # noqa: F401  (TRAJECTORY_COLUMNS: public here too)
    LEADER_COLUMNS,
    TRAJECTORY_COLUMNS,
    state_column_order,
    trajectory_columns,
)
from swarmpc.framework.figures import draw_figures
from swarmpc.framework.metrics import run_metrics
from swarmpc.framework.scenario import dump_scenario
from swarmpc.framework.simulator import RunResult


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


def write_results(run: RunResult, directory: str | os.PathLike, figures: bool = True) -> Path:
    """Write the result directory of ``run`` and return its path.

    ``summary.json`` holds the run's identification (scenario, solver, seed, n_uav, steps,
    interrupted), :func:`swarmpc.framework.metrics.run_metrics` (the safety figures and the
    ``certificate`` that ``swarmpc verify`` recomputes from the directory, then formation,
    horizon, solve-time, status and fallback figures), the wall times (s) and the versions.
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
        **run_metrics(run),
        "wall_time_s": run.wall_time,
        "first_step_s": run.first_step_time,
        "versions": versions(),
    }
    atomic_write(out / "summary.json", json.dumps(json_ready(summary), indent=2) + "\n")
    if figures:
        draw_figures(out)
    return out

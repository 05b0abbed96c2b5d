"""The validation report directory: report.md, CSV tables, figures and validation.json.

Files (all written atomically with :func:`swarmpc.framework.analysis.results.atomic_write`):

``report.md``
    Tables a reader can judge, the figures, the command, the validation targets (see
    :func:`targets`) next to the measured values.
``validation.json``
    :func:`~swarmpc.validation.same_instance.summarise` (``gap_denominator = "free"``,
    ``feasibility_tolerance``, per solver ``n``, ``n_gaps``, ``gap_median``, ``gap_p95``,
    ``gap_max``, ``gap_total_*``, ``infeasible_instances``, ``hard_violations``,
    ``time_median_ms``, ... and ``by_phase``; gaps are fractions) plus ``"instances": N``,
    ``"no_feasible_plan"`` (instances where no answer is feasible),
    ``"closed_loop"`` (:func:`~swarmpc.validation.closed_loop.aggregate` per solver, the
    Fig. 22 ordering), ``"targets"`` and ``"meta"``.
``instances.csv``
    Every row of :func:`~swarmpc.validation.same_instance.compare`.
``summary_by_phase.csv``
    Per solver and phase (``all`` included) the summary figures.
``closed_loop.csv``, ``closed_loop_steps.csv``
    One row per (solver, seed); one row per (solver, seed, step) with J(k) and the mean solve
    time (the data of the per-step figures).
``gap_distribution.png``, ``solve_time_distribution.png``, ``runtime_per_step.png`` (the
paper's Fig. 21), ``objective_per_step.png`` (Fig. 22), ``total_objective.png``
    The figures (matplotlib, Agg).
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.results import atomic_write, json_ready, versions
from swarmpc.framework.core.lazy import require
from swarmpc.validation.closed_loop import METRICS, LoopRun, aggregate
from swarmpc.validation.instances import PHASES
from swarmpc.validation.same_instance import REFERENCE, summarise

#: relative cost margin for "a beats b" on one instance (the hybrid against IPOPT)
WIN_MARGIN = 1e-9
#: floor of the relative margin's denominator (the gap's epsilon)
WIN_EPSILON = 1e-6
#: the PIO family and PSO: the solvers of the paper's Fig. 22 ordering
FIG22_SOLVERS = ("pso", "pio", "cmpio", "apcmpio")
#: gaps below this fraction are drawn at it on the log-scale gap axis
GAP_FLOOR = 1e-8
INSTANCE_COLUMNS = (
    "instance",
    "k",
    "t",
    "uav",
    "part",
    "phase",
    "solver",
    "cost",
    "best_cost",
    "fixed_cost",
    "gap",
    "gap_total",
    "violation",
    "feasible",
    "fallback",
    "status",
    "time_ms",
)
PHASE_COLUMNS = (
    "solver",
    "phase",
    "n",
    "n_gaps",
    "gap_median",
    "gap_p90",
    "gap_p95",
    "gap_p99",
    "gap_max",
    "gap_total_median",
    "gap_total_p95",
    "gap_total_max",
    "infeasible_instances",
    "hard_violations",
    "time_median_ms",
    "time_p95_ms",
)


# --------------------------------------------------------------------------- CSV tables


def _cell(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def csv_text(columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV text with a header of ``columns``; floats written exactly (``repr``)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r[c]) for c in columns])
    return buf.getvalue()


def phase_rows(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """summary_by_phase.csv rows: per solver ``all`` then each phase present."""
    out = []
    for name, entry in _solver_entries(summary).items():
        parts = [("all", entry)] + [(ph, entry["by_phase"][ph]) for ph in entry["by_phase"]]
        for phase, s in parts:
            out.append({"solver": name, "phase": phase, **{c: s[c] for c in PHASE_COLUMNS[2:]}})
    return out


def step_rows(runs: Sequence[LoopRun]) -> list[dict[str, Any]]:
    """closed_loop_steps.csv rows: solver, seed, k, t, J(k), mean solve time (ms)."""
    return [
        {
            "solver": r.solver,
            "seed": r.seed,
            "k": k,
            "t": float(r.times[k]),
            "objective": float(r.objective[k]),
            "solve_time_ms": 1e3 * float(r.solve_time[k]),
        }
        for r in runs
        for k in range(len(r.objective))
    ]


# --------------------------------------------------------------------------- analyses


def _solver_entries(summary: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    return {k: v for k, v in summary.items() if isinstance(v, dict) and "by_phase" in v}


def pairwise_wins(
    rows: Sequence[Mapping[str, Any]], solver: str, other: str, margin: float = WIN_MARGIN
) -> dict[str, int] | None:
    """On how many instances ``solver`` beats ``other`` (None if either has no rows).

    ``lower_cost``: both feasible and ``(J_other - J_solver) / max(|J_other|, 1e-6) >
    margin``; ``higher_cost``: the converse; ``equal``: both feasible otherwise;
    ``feasible_only_solver`` / ``feasible_only_other``: one of the two answers is feasible.
    """
    a = {r["instance"]: r for r in rows if r["solver"] == solver}
    b = {r["instance"]: r for r in rows if r["solver"] == other}
    common = sorted(set(a) & set(b))
    if not common:
        return None
    out = dict.fromkeys(
        ("compared", "lower_cost", "higher_cost", "equal", "feasible_only_solver"), 0
    )
    out["feasible_only_other"] = 0
    for i in common:
        ra, rb = a[i], b[i]
        out["compared"] += 1
        if ra["feasible"] and rb["feasible"]:
            rel = (rb["cost"] - ra["cost"]) / max(abs(rb["cost"]), WIN_EPSILON)
            key = "lower_cost" if rel > margin else "higher_cost" if rel < -margin else "equal"
            out[key] += 1
        elif ra["feasible"]:
            out["feasible_only_solver"] += 1
        elif rb["feasible"]:
            out["feasible_only_other"] += 1
    return out


def no_feasible_plan(rows: Sequence[Mapping[str, Any]]) -> int:
    """Number of instances where no answer (the reference's included) is feasible."""
    best = {r["instance"]: r["best_cost"] for r in rows}
    return sum(1 for v in best.values() if not math.isfinite(v))


def fig22_ordering(closed: Mapping[str, Mapping[str, Any]]) -> dict[str, Any] | None:
    """Whether APCMPIO has the lowest mean total objective of the PIO family and PSO.

    None when APCMPIO or all of the others are missing from the closed-loop comparison.
    """
    present = [s for s in FIG22_SOLVERS if s in closed]
    if "apcmpio" not in present or len(present) < 2:
        return None
    means = {s: closed[s]["total_objective"]["mean"] for s in present}
    order = sorted(present, key=lambda s: means[s])
    return {"holds": order[0] == "apcmpio", "order": order, "mean_total_objective": means}


def _fmt(value: Any, spec: str = ".3g") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a" if value is None or math.isnan(value) else str(value)
    return format(value, spec)


def _pct(fraction: float) -> str:
    return _fmt(100.0 * fraction if fraction is not None else None)


def targets(
    summary: Mapping[str, Any],
    closed: Mapping[str, Mapping[str, Any]],
    wins: Mapping[str, int] | None,
) -> list[dict[str, Any]]:
    """The validation targets with the measured values (``met`` None when not measured).

    The targets: APCMPIO's median and p95 gap to IPOPT, a feasible APCMPIO answer wherever a
    feasible plan is known, no hard violations in the applied controls, the hybrid's median
    gap, its wins over IPOPT (counted) and the paper's Fig. 22 ordering.
    """
    out: list[dict[str, Any]] = []
    apc = summary.get("apcmpio")
    hyb = summary.get("apcmpio+ipopt")

    def add(target: str, measured: str, met: bool | None) -> None:
        out.append({"target": target, "measured": measured, "met": met})

    def at_most(value: float, bound: float) -> bool | None:
        return None if not math.isfinite(value) else bool(value <= bound)

    if apc:
        add(
            "apcmpio: median gap <= 0.5 %",
            f"{_pct(apc['gap_median'])} %",
            at_most(apc["gap_median"], 0.005),
        )
        add("apcmpio: p95 gap <= 5 %", f"{_pct(apc['gap_p95'])} %", at_most(apc["gap_p95"], 0.05))
        add(
            "apcmpio: a feasible answer wherever a feasible plan is known (same instances)",
            f"infeasible on {apc['infeasible_instances']} of {apc['n']}; hard violations on "
            f"{apc['hard_violations']} ({summary.get('no_feasible_plan', 0)} instances have "
            "no known feasible plan)",
            apc["infeasible_instances"] == 0,
        )
    if "apcmpio" in closed:
        c = closed["apcmpio"]
        n_bad = int(c["violating_plans"]["total"])
        add(
            "apcmpio: zero hard-constraint violations in the applied controls (closed loop)",
            f"{n_bad} violating plans over {c['seeds']} seeds",
            n_bad == 0,
        )
    if hyb:
        add(
            "apcmpio+ipopt: median gap <= 0.01 %",
            f"{_pct(hyb['gap_median'])} %",
            at_most(hyb["gap_median"], 1e-4),
        )
    if wins is not None:
        add(
            "apcmpio+ipopt: instances where it beats one warm-started IPOPT (counted)",
            f"lower cost on {wins['lower_cost']}, feasible where IPOPT is not on "
            f"{wins['feasible_only_solver']}, of {wins['compared']}",
            None,
        )
    order = fig22_ordering(closed)
    if order is not None:
        ranks = ", ".join(
            f"{s} {_fmt(order['mean_total_objective'][s], '.5g')}" for s in order["order"]
        )
        add(
            "closed loop: APCMPIO has the lowest total objective of the PIO family and PSO "
            "(Fig. 22)",
            ranks,
            order["holds"],
        )
    return out


# --------------------------------------------------------------------------- figures


def _figure(figsize: tuple[float, float]) -> Any:
    require("matplotlib").use("Agg")
    from matplotlib.figure import Figure  # deferred: matplotlib (heavy)

    return Figure(figsize=figsize, dpi=110, layout="constrained")


def _save(fig: Any, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write(path, buf.getvalue())
    return path


def _colours(names: Sequence[str]) -> dict[str, Any]:
    from matplotlib import colormaps  # deferred: matplotlib (heavy)

    cmap = colormaps["tab10"]
    return {n: cmap(i % 10) for i, n in enumerate(names)}


def plot_gaps(rows: Sequence[Mapping[str, Any]], names: Sequence[str]) -> Any:
    """ECDF of the gap (%) per solver, log-scale x; gaps below GAP_FLOOR drawn at it."""
    fig = _figure((7.0, 4.2))
    ax = fig.add_subplot()
    colours = _colours(names)
    for name in names:
        g = np.array([r["gap"] for r in rows if r["solver"] == name], dtype=float)
        g = np.sort(np.maximum(g[np.isfinite(g)], GAP_FLOOR)) * 100.0
        if len(g):
            ax.step(
                g, np.arange(1, len(g) + 1) / len(g), where="post", label=name, color=colours[name]
            )
    ax.set_xscale("log")
    ax.set_xlabel(f"gap to the best known cost (%; gaps below {100 * GAP_FLOOR:g} % drawn there)")
    ax.set_ylabel("fraction of instances")
    ax.set_ylim(0, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Same-instance comparison: gap distribution (feasible answers)", fontsize=11)
    return fig


def plot_solve_times(
    rows: Sequence[Mapping[str, Any]], runs: Sequence[LoopRun], names: Sequence[str]
) -> Any:
    """Box plots (log scale) of the same-instance solve times and the closed-loop per-step
    mean solve times (step 0, with the compilation, excluded)."""
    fig = _figure((8.0, 4.0))
    panels = []
    if rows:
        panels.append(
            (
                "same instances: solve time per subproblem",
                {n: [r["time_ms"] for r in rows if r["solver"] == n] for n in names},
            )
        )
    if runs:
        panels.append(
            (
                "closed loop: mean solve time per UAV and step",
                {
                    n: np.concatenate(
                        [1e3 * r.solve_time[1:] for r in runs if r.solver == n] or [np.zeros(0)]
                    )
                    for n in names
                },
            )
        )
    for i, (title, data) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        keep = [n for n in names if len(data[n])]
        ax.boxplot([np.asarray(data[n], dtype=float) for n in keep], whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(keep) + 1), keep, rotation=30, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("ms (box: quartiles, whiskers: 5-95 %)")
        ax.set_title(title, fontsize=9)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.suptitle("Solve times", fontsize=11)
    return fig


def plot_per_step(
    closed: Mapping[str, Mapping[str, Any]],
    key: str,
    ylabel: str,
    title: str,
    band: tuple[str, str] | None = None,
    first: int = 0,
) -> Any:
    """One curve per solver of a per-step mean (``key`` of :func:`aggregate`), log-scale y;
    ``band``: the keys of a lower and an upper curve to shade; steps from ``first`` on."""
    fig = _figure((7.5, 4.2))
    ax = fig.add_subplot()
    colours = _colours(list(closed))
    for name, c in closed.items():
        t, y = np.asarray(c["times"])[first:], np.asarray(c[key])[first:]
        ax.plot(t, y, label=f"{name} ({c['seeds']} seeds)", color=colours[name], lw=1.2)
        if band is not None and c["seeds"] > 1:
            lo, hi = np.asarray(c[band[0]])[first:], np.asarray(c[band[1]])[first:]
            ax.fill_between(t, lo, hi, color=colours[name], alpha=0.15, lw=0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    return fig


def plot_total_objective(closed: Mapping[str, Mapping[str, Any]]) -> Any:
    """Bar of the mean total objective per solver, error bars one std across seeds."""
    fig = _figure((6.5, 4.0))
    ax = fig.add_subplot()
    names = list(closed)
    colours = _colours(names)
    mean = [closed[n]["total_objective"]["mean"] for n in names]
    std = [closed[n]["total_objective"]["std"] for n in names]
    ax.bar(range(len(names)), mean, yerr=std, capsize=4, color=[colours[n] for n in names])
    ax.set_xticks(range(len(names)), names, rotation=30, fontsize=8)
    ax.set_ylabel("total objective (sum over steps and UAVs)")
    ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle("Closed loop: mean total objective (error bar: std across seeds)", fontsize=11)
    return fig


def closed_loop_figures(closed: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The closed-loop figures by file name (paper Figs. 21-22 and the total-objective bar)."""
    return {
        "objective_per_step.png": plot_per_step(
            closed,
            "objective_per_step_mean",
            "J(k): sum over UAVs of the cost",
            "Closed loop: total objective per step, mean and range over seeds (paper Fig. 22)",
            band=("objective_per_step_min", "objective_per_step_max"),
        ),
        "runtime_per_step.png": plot_per_step(
            closed,
            "solve_time_per_step_mean_ms",
            "mean solve time per UAV (ms)",
            "Closed loop: average runtime per step from k = 1, mean over seeds (paper Fig. 21)",
            first=1,  # step 0 includes the one-time compilation
        ),
        "total_objective.png": plot_total_objective(closed),
    }


# --------------------------------------------------------------------------- markdown


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _pm(stat: Mapping[str, float], spec: str = ".3g") -> str:
    return f"{_fmt(stat['mean'], spec)} ± {_fmt(stat['std'], spec)}"


def _same_instance_md(
    summary: Mapping[str, Any],
    rows: Sequence[Mapping[str, Any]],
    wins: Mapping[str, int] | None,
    every: int,
) -> list[str]:
    entries = _solver_entries(summary)
    parts = [
        "## Same-instance comparison",
        "",
        f"{summary['instances']} MPC instances recorded from the closed loop driven by "
        f"`apcmpio` (steps k = 0, {every}, {2 * every}, ...; every subproblem of every UAV). "
        "Each instance is "
        "re-solved by every solver from the warm start the closed loop gave it; the reference "
        "is the best feasible cost found by any solver or by IPOPT started from the warm "
        "start, the hold-the-state plan and every solver's answer (`reference` row). Gap = "
        "(J - J_best) / max(|J_best - F|, 1e-6) against the part of the cost the subproblem "
        "can change (F: the part of eqs. 21-22 its fixed controls decide, J_z for an xy "
        "subproblem, J_xy for a z one, 0 for a coupled problem); *total gap* = (J - J_best) / "
        "max(|J_best|, 1e-6) beside it; both over feasible answers, *gaps* counts them. One "
        f"feasibility tolerance for every answer and the reference's IPOPT: summed violation "
        f"<= {_fmt(summary.get('feasibility_tolerance', 1e-6))}; *infeasible* = a feasible "
        "plan is known but the answer is infeasible; *hard violations* = the answer violates "
        "the hard constraints by more than that tolerance.",
        "",
        md_table(
            [
                "solver",
                "n",
                "gaps",
                "gap median %",
                "p90 %",
                "p95 %",
                "p99 %",
                "max %",
                "total gap median %",
                "total p95 %",
                "total max %",
                "infeasible",
                "hard violations",
                "time median ms",
                "time p95 ms",
            ],
            [
                [
                    n,
                    e["n"],
                    e["n_gaps"],
                    _pct(e["gap_median"]),
                    _pct(e["gap_p90"]),
                    _pct(e["gap_p95"]),
                    _pct(e["gap_p99"]),
                    _pct(e["gap_max"]),
                    _pct(e["gap_total_median"]),
                    _pct(e["gap_total_p95"]),
                    _pct(e["gap_total_max"]),
                    e["infeasible_instances"],
                    e["hard_violations"],
                    _fmt(e["time_median_ms"]),
                    _fmt(e["time_p95_ms"]),
                ]
                for n, e in entries.items()
            ],
        ),
        "",
        "### By phase",
        "",
        md_table(
            [
                "solver",
                "phase",
                "n",
                "gaps",
                "gap median %",
                "p95 %",
                "max %",
                "infeasible",
                "hard violations",
            ],
            [
                [
                    n,
                    ph,
                    s["n"],
                    s["n_gaps"],
                    _pct(s["gap_median"]),
                    _pct(s["gap_p95"]),
                    _pct(s["gap_max"]),
                    s["infeasible_instances"],
                    s["hard_violations"],
                ]
                for n, e in entries.items()
                if n != REFERENCE
                for ph, s in e["by_phase"].items()
            ],
        ),
        "",
        "Instances per phase: "
        + "; ".join(f"{ph} {n}" for ph, n in _phase_counts(rows))
        + f". Instances without any known feasible plan (every answer, the reference's "
        f"included, counts a hard violation there): {summary['no_feasible_plan']}.",
        "",
        "![gap distribution](gap_distribution.png)",
        "",
    ]
    if wins is not None:
        parts += [
            f"`apcmpio+ipopt` against one warm-started `ipopt` on the same {wins['compared']} "
            f"instances: lower cost (by more than {WIN_MARGIN:g} relative) on "
            f"{wins['lower_cost']}, higher on {wins['higher_cost']}, equal on {wins['equal']}; "
            f"feasible where IPOPT is not on {wins['feasible_only_solver']}, the converse on "
            f"{wins['feasible_only_other']}.",
            "",
        ]
    return parts


def _phase_counts(rows: Sequence[Mapping[str, Any]]) -> list[tuple[str, int]]:
    inst = {r["instance"]: r["phase"] for r in rows}
    return [(ph, sum(1 for p in inst.values() if p == ph)) for ph in PHASES]


def _closed_loop_md(closed: Mapping[str, Mapping[str, Any]], seeds: Sequence[int]) -> list[str]:
    order = fig22_ordering(closed)
    rows = []
    for n, c in closed.items():
        rows.append(
            [
                n,
                c["seeds"],
                _pm(c["total_objective"], ".6g"),
                _pm(c["solve_time_mean_ms"]),
                _pm(c["formation_error_xy_mean_m"]),
                _pm(c["formation_error_xy_final_m"]),
                f"{_pm(c['min_separation_m'])} (worst {_fmt(c['min_separation_m']['min'])})",
                f"{_pm(c['min_clearance_m'])} (worst {_fmt(c['min_clearance_m']['min'])})",
                _fmt(c["table5_violations"]["max"], ".0f"),
                _fmt(c["collisions"]["max"], ".0f"),
                _fmt(c["violating_plans"]["max"], ".0f"),
                _pm(c["fallbacks"]),
            ]
        )
    seed_text = f"{seeds[0]} .. {seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
    parts = [
        "## Closed-loop comparison (the paper's Figs. 21-22)",
        "",
        f"Each solver drives the swarm through the whole scenario with seeds {seed_text}. "
        "Mean ± standard deviation across seeds (ddof = 1); the total objective is the sum "
        "over steps and UAVs of the applied plans' cost (shared definition); the solve time "
        "excludes step 0 (one-time compilation). Table-5 violations, collisions and "
        "violating plans: the largest count of any seed.",
        "",
        md_table(
            [
                "solver",
                "seeds",
                "total objective",
                "solve time ms",
                "formation error mean m",
                "formation error final m",
                "min separation m",
                "min clearance m",
                "Table-5 viol. (max)",
                "collisions (max)",
                "violating plans (max)",
                "fallbacks",
            ],
            rows,
        ),
        "",
    ]
    if order is not None:
        ranks = " < ".join(
            f"{s} ({_fmt(order['mean_total_objective'][s], '.5g')})" for s in order["order"]
        )
        verdict = (
            "holds: APCMPIO has the lowest mean total objective"
            if order["holds"]
            else f"does **not** hold: {order['order'][0]} has the lowest mean total objective, "
            "not APCMPIO"
        )
        parts += [f"The ordering of the paper's Fig. 22 {verdict}: {ranks}.", ""]
    parts += [
        "![objective per step](objective_per_step.png)",
        "",
        "![total objective](total_objective.png)",
        "",
        "![runtime per step](runtime_per_step.png)",
        "",
    ]
    return parts


def report_markdown(
    *,
    scenario_name: str,
    command: str,
    summary: Mapping[str, Any],
    rows: Sequence[Mapping[str, Any]],
    closed: Mapping[str, Mapping[str, Any]],
    seeds: Sequence[int],
    wins: Mapping[str, int] | None,
    goals: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
    files: Sequence[str],
) -> str:
    """The text of report.md."""
    parts = [
        f"# Validation of the solvers on scenario `{scenario_name}`",
        "",
        f"Produced by `{command}` (executor: {meta['executor']}; wall time "
        f"{_fmt(meta['wall_time_s'], '.1f')} s; swarmpc {meta['versions'].get('swarmpc')}).",
        "",
    ]
    if rows:
        parts += _same_instance_md(summary, rows, wins, int(meta["every"]))
    else:
        parts += ["## Same-instance comparison", "", "Skipped (`--skip-instances`).", ""]
    if closed:
        parts += _closed_loop_md(closed, seeds)
    else:
        parts += ["## Closed-loop comparison", "", "Skipped (`--skip-closed-loop`).", ""]
    if rows or closed:
        parts += ["![solve times](solve_time_distribution.png)", ""]
    verdict = {True: "yes", False: "**no**", None: "(counted)"}
    parts += [
        "## Targets",
        "",
        md_table(
            ["target", "measured", "met"],
            [[g["target"], g["measured"], verdict[g["met"]]] for g in goals],
        ),
        "",
        "## Files",
        "",
        *[f"- `{f}`" for f in files],
        "",
    ]
    return "\n".join(parts)


# --------------------------------------------------------------------------- writer


def write_report(
    directory: str | Path,
    *,
    scenario_name: str,
    rows: Sequence[Mapping[str, Any]],
    runs: Sequence[LoopRun],
    seeds: Sequence[int],
    command: str,
    meta: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Write the report directory; returns the validation.json content.

    Parameters
    ----------
    directory
        Output directory (created).
    scenario_name
        Name of the scenario (titles).
    rows
        Rows of :func:`~swarmpc.validation.same_instance.compare` (empty: part skipped).
    runs
        Closed-loop runs of :func:`~swarmpc.validation.closed_loop.run_closed_loop` (empty:
        part skipped).
    seeds
        The closed-loop seeds.
    command
        The command line that produced the report (quoted in report.md).
    meta
        Extra facts for validation.json's ``"meta"`` (``every``, ``executor``,
        ``wall_time_s``, ...).
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"every": None, "executor": "?", "wall_time_s": float("nan"), **dict(meta or {})}
    meta.update({"scenario": scenario_name, "command": command, "versions": versions()})
    names = list(dict.fromkeys(r["solver"] for r in rows if r["solver"] != REFERENCE))
    names += [r.solver for r in runs if r.solver not in names]
    summary = summarise(rows) if rows else {"instances": 0}
    summary["no_feasible_plan"] = no_feasible_plan(rows)
    closed = aggregate(runs)
    wins = pairwise_wins(rows, "apcmpio+ipopt", "ipopt")
    goals = targets(summary, closed, wins)
    files: list[str] = []

    def put(name: str, data: str | bytes) -> None:
        atomic_write(out / name, data)
        files.append(name)

    if rows:
        put("instances.csv", csv_text(INSTANCE_COLUMNS, rows))
        put("summary_by_phase.csv", csv_text(PHASE_COLUMNS, phase_rows(summary)))
        _save(plot_gaps(rows, names), out / "gap_distribution.png")
        files.append("gap_distribution.png")
    if runs:
        put(
            "closed_loop.csv",
            csv_text(
                ("solver", "seed", *METRICS, "status_counts", "fallback_counts"),
                [r.row() for r in runs],
            ),
        )
        put(
            "closed_loop_steps.csv",
            csv_text(("solver", "seed", "k", "t", "objective", "solve_time_ms"), step_rows(runs)),
        )
        for name, fig in closed_loop_figures(closed).items():
            _save(fig, out / name)
            files.append(name)
    if rows or runs:
        _save(plot_solve_times(rows, runs, names), out / "solve_time_distribution.png")
        files.append("solve_time_distribution.png")
    doc: dict[str, Any] = dict(summary)
    if wins is not None and "apcmpio+ipopt" in doc:
        doc["apcmpio+ipopt"] = {**doc["apcmpio+ipopt"], "vs_ipopt": wins}
        doc["apcmpio+ipopt"]["beats_ipopt_instances"] = wins["lower_cost"]
    doc["closed_loop"] = {
        "seeds": list(seeds) if runs else [],
        "solvers": closed,
        "fig22_ordering": fig22_ordering(closed),
    }
    doc["targets"] = goals
    doc["meta"] = meta
    files += ["validation.json", "report.md"]
    atomic_write(out / "validation.json", json.dumps(json_ready(doc), indent=2) + "\n")
    atomic_write(
        out / "report.md",
        report_markdown(
            scenario_name=scenario_name,
            command=command,
            summary=summary,
            rows=rows,
            closed=closed,
            seeds=list(seeds),
            wins=wins,
            goals=goals,
            meta=meta,
            files=files,
        ),
    )
    return doc

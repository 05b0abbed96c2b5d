"""The fault sweep: one scenario flown over faulty channels, cell by cell.

Fault sweep (``swarmpc validate --faults``)
    The scenario (default: the paper's) flown with ``packet_loss`` in ``losses``,
    ``delay_steps`` in ``delays`` and ``position_noise_m`` in ``noises`` (every combination;
    the other ``[faults]`` keys, e.g. the margins, are the scenario's;
    :mod:`swarmpc.framework.mission.faults`), one run per cell: min separation and
    separation violations (pairs closer than 2 R^p) at the samples and along the steps,
    collisions (steps whose segment enters an obstacle), protection-zone growth (samples
    deeper in a zone than at the start, the rule of ``swarmpc verify``), Table 5
    violations, all on the true states, the formation error (mean and final, horizontal)
    and the steps without a plan that holds every hard row, against loss rate, delay and
    noise, with a figure.

Every run is an independent task on a :class:`concurrent.futures.Executor`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.metrics import run_metrics
from swarmpc.framework.analysis.results import atomic_write
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.mission.faults import FaultSettings
from swarmpc.validation.journal import Journal, run_tasks
from swarmpc.validation.report import csv_text, md_table

LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DELAYS = (0, 1, 2, 3, 4)
NOISES = (0.0,)
FAULT_COLUMNS = (
    "packet_loss",
    "delay_steps",
    "position_noise_m",
    "min_separation_m",
    "separation_violations",
    "min_separation_along_steps_m",
    "separation_violations_along_steps",
    "collisions",
    "min_clearance_m",
    "zone_growth_samples",
    "table5_violations",
    "formation_error_mean_m",
    "formation_error_final_m",
    "infeasible_steps",
    "plans_lost",
    "plans_sent",
)


def _metrics(run: Any) -> dict[str, Any]:
    m = run_metrics(run)
    f = m.safety
    return {
        "min_separation_m": f.min_separation_m,
        "separation_violations": f.separation_violations,
        "min_separation_along_steps_m": f.min_separation_along_steps_m,
        "separation_violations_along_steps": f.separation_violations_along_steps,
        "collisions": f.collisions,
        "min_clearance_m": f.min_clearance_m,
        "zone_growth_samples": f.intrusion_growth_after_start,
        "table5_violations": f.table5_violations["total"],
        "formation_error_mean_m": m.formation_error_xy_mean_m,
        "formation_error_final_m": m.formation_error_xy_final_m,
        "infeasible_steps": int(sum(1 for row in run.status for s in row if s != "ok")),
    }


def fault_task(scenario: Any, loss: float, delay: int, noise: float, seed: int) -> dict:
    """One closed-loop run of ``scenario`` over a faulty channel (the scenario's other
    ``[faults]`` keys kept)."""
    faults = dataclasses.replace(
        scenario.faults, packet_loss=loss, delay_steps=delay, position_noise_m=noise, seed=seed
    )
    run = simulate(dataclasses.replace(scenario, faults=faults))
    comm = run.comm or {"sent": 0, "lost": 0}
    row = {"packet_loss": loss, "delay_steps": delay, "position_noise_m": noise}
    row.update(_metrics(run))
    row.update({"plans_lost": comm["lost"], "plans_sent": comm["sent"]})
    return row


def fault_key(row: dict[str, Any]) -> tuple[float, float, int]:
    """The cell of a fault-sweep row: (noise, loss, delay)."""
    return (float(row["position_noise_m"]), float(row["packet_loss"]), int(row["delay_steps"]))


def fault_sweep(
    scenario: Any,
    *,
    losses: Sequence[float] = LOSSES,
    delays: Sequence[int] = DELAYS,
    noises: Sequence[float] = NOISES,
    seed: int = 0,
    executor: Executor | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    journal: Journal | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`fault_task` over the noise x loss x delay grid (in that order).

    Parameters
    ----------
    scenario
        The scenario flown in every cell.
    losses, delays, noises
        Packet-loss rates in [0, 1], delays (samples, >= 0) and position-noise standard
        deviations (m, >= 0).
    seed
        Seed of the fault draws.
    executor
        Runs the cells (None: one after the other in this process).
    on_done
        Called with each new row as it lands (completion order; the progress of the CLI).
    journal
        Cells already in it (keyed by :func:`fault_key`) are not flown again; each new row is
        added as it lands (:class:`~swarmpc.validation.journal.Journal`).
    """
    cells = [(float(p), int(d), float(s)) for s in noises for p in losses for d in delays]
    for p, d, s in cells:
        if not 0.0 <= p <= 1.0:
            raise ConfigurationError(f"must be in [0, 1], got {p}", "losses")
        if d < 0:
            raise ConfigurationError(f"must be >= 0, got {d}", "delays")
        if not s >= 0:
            raise ConfigurationError(f"must be >= 0, got {s}", "noises")
    tasks = [((s, p, d), (scenario, p, d, s, seed)) for p, d, s in cells]
    rows = run_tasks(tasks, fault_task, executor, journal=journal, on_done=on_done)
    return [rows[(s, p, d)] for p, d, s in cells]


# --------------------------------------------------------------------------- reports
def _margin_lines(scenario: Any, noises: Sequence[float]) -> list[str]:
    """The margin rules of :mod:`swarmpc.framework.mission.faults` with the scenario's numbers."""
    f = getattr(scenario, "faults", None) or FaultSettings()
    model, dt = scenario.model, scenario.dt
    rule = dataclasses.replace(f, position_noise_m=0.0).margin_rule(model, dt)
    a_max, c_max = rule.a_max, rule.c_max
    ages = range(0, 6)
    lines = [
        "## Margins (`swarmpc.framework.faults`)",
        "",
        f"Channel rules: `launch_exchange = {str(f.launch_exchange).lower()}`, "
        f"`priority_hold_m = {f.priority_hold_m:g}`, `mutual_margin = {f.mutual_margin!r}` "
        "(docs/safety.md). "
        f"Stale plans: `stale_margin = {f.stale_margin!r}`, "
        f"`stale_margin_cap_m = {f.stale_margin_cap_m:g}`, `margin_growth = "
        f"{f.margin_growth!r}`. The receiver's position at k + 1 is fixed by its state at k "
        "(eq. 3), so the first separation row its control acts on (the step k + 1 -> k + 2) "
        "faces a plan a samples old n = a + 2 samples after it was made; the sender flew its "
        "first command, then may have re-planned: with |w(k+1) - w(k)| <= a_max tau "
        f"(a_max = hypot(dv_max, v_max dpsi_max, dlambda_max) = {a_max:.2f} m/s^2) and "
        f"|w - w'| <= c_max = hypot(2 v_max, lambda_max - lambda_min) = {c_max:.1f} m/s "
        "(Table 5, eq. 5) it is within D_reach(n) = tau sum_{l=2}^{n-1} min(c_max, a_max tau "
        "(l - 1)) of the constant-velocity continuation of its plan, plus the plan's own "
        "deviation from that continuation (its accelerations and the extrapolation).",
        "",
        md_table(
            ["plan age (samples)", *[str(a) for a in ages]],
            [["D_reach(a + 2) (m)", *[f"{rule.reach(a + 2):.2f}" for a in ages]]],
        ),
        "",
        "Noise (per-axis bound E = noise_bound_sigmas sigma, "
        f"noise_bound_sigmas = {f.noise_bound_sigmas:g}; the simulated noise is clipped there): "
        "the controllers plan with R^p + sqrt(3) E (own position: obstacles, workspace, and "
        "twice in the separation: own error and the offset of a received plan) plus "
        "E sqrt(2 + g(n)^2) per plan (the sender's error when it planned, g(n) = |1 - (n - 1) "
        "tau^2 / beta_z|), and with the limits of eq. 3 tightened: x, y errors do not enter v, "
        "psi or lambda; a z error e enters the vertical rate as e / beta_z and lambda(k+1) as "
        "e tau / beta_z, so dlambda_max' = dlambda_max - E / beta_z and lambda_max' = "
        "lambda_max - E tau / beta_z (lambda_min' likewise).",
        "",
    ]
    rows = []
    for s in noises:
        if s <= 0:
            continue
        fs = dataclasses.replace(f, position_noise_m=float(s), delay_steps=0)
        m, st = fs.controller_view(model, scenario.mpc, dt)
        e = fs.noise_bound_m
        sender = fs.margin_rule(model, dt).noise(0)
        rows.append(
            [
                f"{s:g}",
                f"{e:.2f}",
                f"{st.protection_radius:.2f}",
                f"{sender:.2f}",
                f"{m.dlambda_max:.2f}",
                f"[{m.lambda_min:.2f}, {m.lambda_max:.2f}]",
                f"{math.degrees(m.dpsi_max):g} / {m.dv_max:g}",
            ]
        )
    if rows:
        lines += [
            md_table(
                [
                    "noise sigma (m)",
                    "E (m)",
                    "planned R^p (m)",
                    "sender noise margin, a = 0 (m)",
                    "dlambda_max' (m/s^2)",
                    "lambda bounds' (m/s)",
                    "dpsi_max (deg/s) / dv_max (m/s^2), unchanged",
                ],
                rows,
            ),
            "",
        ]
    return lines


def write_fault_report(
    rows: Sequence[dict], out: Path, command: str, rp: float, scenario: Any = None
) -> Path:
    """``faults.csv``, ``faults.png`` and ``faults.md`` in ``out``.

    Parameters
    ----------
    rows
        Rows of :func:`fault_sweep`.
    out
        Report directory (created).
    command
        The command line quoted in the report.
    rp
        R^p (m) of the scenario: separation is violated below 2 R^p.
    scenario
        The scenario swept; when given, the report lists its margin rules and numbers.
    """
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "faults.csv", csv_text(FAULT_COLUMNS, rows))
    _fault_figure(rows, out / "faults.png", rp)
    ok = [
        r
        for r in rows
        if r["separation_violations"] == 0
        and r["separation_violations_along_steps"] == 0
        and r["collisions"] == 0
        and r["table5_violations"] == 0
    ]
    grown = [r for r in rows if r.get("zone_growth_samples", 0)]
    counted = sum(1 for r in rows if "zone_growth_samples" in r)
    zones = f"{len(grown)} of {counted} cells" if counted else "zone growth not counted: no cells"
    noises = sorted({float(r["position_noise_m"]) for r in rows})
    body = [
        "# Communication-fault sweep",
        "",
        f"Command: `{command}`",
        "",
        f"One closed-loop run per cell; separation is violated below 2 R^p = {2 * rp:g} m, "
        "at the samples and along each step (closed form). Separation, clearance (collisions: "
        "steps whose segment enters an obstacle) and Table 5 are measured on the true states. "
        f"{len(ok)} of {len(rows)} cells keep separation >= 2 R^p at the samples and along "
        "the steps with 0 collisions and 0 Table 5 violations; "
        f"{zones} have samples deeper in a protection zone than at the start (zone growth, "
        "the rule of `swarmpc verify`).",
        "",
        md_table(
            [
                "noise (m)",
                "loss",
                "delay (steps)",
                "min separation at the samples / along steps (m)",
                "separation violations (samples / steps)",
                "collisions",
                "min clearance (m)",
                "zone growth (samples)",
                "Table 5 violations",
                "formation error mean / final (m)",
                "steps without a feasible plan",
                "plans lost",
            ],
            [
                [
                    f"{r['position_noise_m']:g}",
                    f"{r['packet_loss']:g}",
                    r["delay_steps"],
                    f"{r['min_separation_m']:.2f} / {r['min_separation_along_steps_m']:.2f}",
                    f"{r['separation_violations']} / {r['separation_violations_along_steps']}",
                    r["collisions"],
                    f"{r['min_clearance_m']:.2f}",
                    r.get("zone_growth_samples", "not counted"),
                    r["table5_violations"],
                    f"{r['formation_error_mean_m']:.2f} / {r['formation_error_final_m']:.2f}",
                    r.get("infeasible_steps", ""),
                    f"{r['plans_lost']} / {r['plans_sent']}",
                ]
                for r in rows
            ],
        ),
        "",
        "![fault sweep](faults.png)",
        "",
    ]
    if scenario is not None:
        body += _margin_lines(scenario, noises)
    atomic_write(out / "faults.md", "\n".join(body))
    return out / "faults.md"


def _fault_figure(rows: Sequence[dict], path: Path, rp: float) -> None:
    """Min separation and mean formation error against loss, one line per delay, one
    column per noise level."""
    import matplotlib  # deferred: matplotlib (heavy)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib (heavy)

    delays = sorted({r["delay_steps"] for r in rows})
    noises = sorted({float(r["position_noise_m"]) for r in rows})
    fig, axes = plt.subplots(
        2, len(noises), figsize=(3.6 * len(noises) + 1.0, 6.4), squeeze=False, sharey="row"
    )
    for c, s in enumerate(noises):
        for d in delays:
            mine = sorted(
                (r for r in rows if r["delay_steps"] == d and float(r["position_noise_m"]) == s),
                key=lambda r: r["packet_loss"],
            )
            x = [r["packet_loss"] for r in mine]
            axes[0, c].plot(x, [r["min_separation_m"] for r in mine], "o-", label=f"delay {d}")
            axes[1, c].plot(x, [r["formation_error_mean_m"] for r in mine], "o-")
        axes[0, c].axhline(2 * rp, color="k", ls="--", lw=1, label="2 R^p")
        axes[0, c].set_title(f"position noise {s:g} m")
        axes[1, c].set_xlabel("packet loss probability")
        for ax in axes[:, c]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("min separation (m)")
    axes[1, 0].set_ylabel("mean horizontal formation error (m)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""Safety sweeps (issue 7): communication faults, and randomised obstacle fields.

Fault sweep (``swarmpc validate --faults``)
    The scenario (default: the paper's) flown with ``packet_loss`` in ``losses`` and
    ``delay_steps`` in ``delays`` (every combination, :mod:`swarmpc.framework.faults`, noise
    ``position_noise_m``), one run per cell: min separation, separation violations (pairs
    closer than 2 R^p), collisions (samples inside an obstacle), Table 5 violations and the
    formation error (mean and final, horizontal), against loss rate and delay, with a figure.

Safety sweep (``python -m swarmpc.validation.sweeps safety``)
    Seeded generated obstacle fields (:mod:`swarmpc.framework.generator`: N UAVs, M
    obstacles, ``duration_s``); every obstacle keeps the generator's corridor clearance
    (>= R^p + 3 m) from the leader's path, so no field blocks the leader's corridor outright;
    a seed for which the generator cannot place the obstacles under its rules is excluded and
    listed (``--seeds N`` flies the first N seeds the generator accepts). Per solver and
    seed: collisions, separation violations and Table 5 violations; a run is safe when all
    three are zero. The report gives the share of safe runs per solver
    and lists every failing seed.

Every run is an independent task on a :class:`concurrent.futures.Executor`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from swarmpc.framework.errors import ConfigurationError

LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DELAYS = (0, 1, 2, 3, 4)
FAULT_COLUMNS = (
    "packet_loss",
    "delay_steps",
    "position_noise_m",
    "min_separation_m",
    "separation_violations",
    "collisions",
    "min_clearance_m",
    "table5_violations",
    "formation_error_mean_m",
    "formation_error_final_m",
    "plans_lost",
    "plans_sent",
)
SAFETY_COLUMNS = (
    "seed",
    "solver",
    "safe",
    "collisions",
    "separation_violations",
    "table5_violations",
    "min_clearance_m",
    "min_separation_m",
    "infeasible_steps",
)


def _metrics(run: Any) -> dict[str, Any]:
    from swarmpc.framework.metrics import run_metrics

    m = run_metrics(run)
    return {
        "min_separation_m": m["min_separation_m"],
        "separation_violations": m["separation_violations"],
        "collisions": m["collisions"],
        "min_clearance_m": m["min_clearance_m"],
        "table5_violations": m["table5_violations"]["total"],
        "formation_error_mean_m": m["formation_error_xy_mean_m"],
        "formation_error_final_m": m["formation_error_xy_final_m"],
        "infeasible_steps": int(sum(1 for row in run.status for s in row if s != "ok")),
    }


def fault_task(scenario: Any, loss: float, delay: int, noise: float, seed: int) -> dict:
    """One closed-loop run of ``scenario`` over a faulty channel."""
    import dataclasses

    from swarmpc.framework.faults import FaultSettings
    from swarmpc.framework.simulator import simulate

    faults = FaultSettings(packet_loss=loss, delay_steps=delay, position_noise_m=noise, seed=seed)
    run = simulate(dataclasses.replace(scenario, faults=faults))
    comm = run.comm or {"sent": 0, "lost": 0}
    row = {"packet_loss": loss, "delay_steps": delay, "position_noise_m": noise}
    row.update(_metrics(run))
    row.update({"plans_lost": comm["lost"], "plans_sent": comm["sent"]})
    return row


def fault_sweep(
    scenario: Any,
    *,
    losses: Sequence[float] = LOSSES,
    delays: Sequence[int] = DELAYS,
    noise: float = 0.0,
    seed: int = 0,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`fault_task` over the loss x delay grid (loss-major order)."""
    cells = [(float(p), int(d)) for p in losses for d in delays]
    for p, d in cells:
        if not 0.0 <= p <= 1.0:
            raise ConfigurationError(f"must be in [0, 1], got {p}", "losses")
        if d < 0:
            raise ConfigurationError(f"must be >= 0, got {d}", "delays")
    args = ([scenario] * len(cells), [c[0] for c in cells], [c[1] for c in cells])
    rest = ([noise] * len(cells), [seed] * len(cells))
    if executor is None:
        return [fault_task(*a) for a in zip(*args, *rest, strict=True)]
    return list(executor.map(fault_task, *args, *rest))


def safety_task(seed: int, solver: str, n_uav: int, n_obstacles: int, duration_s: float) -> dict:
    """One generated field flown by ``solver``; ``{"excluded": reason}`` if not generated."""
    from swarmpc.framework.generator import generate_scenario
    from swarmpc.framework.scenario import scenario_from_dict
    from swarmpc.framework.simulator import simulate

    try:
        table = generate_scenario(n_uav, n_obstacles, seed=seed, duration_s=duration_s)
    except ConfigurationError as exc:
        return {"seed": seed, "solver": solver, "excluded": str(exc)}
    run = simulate(scenario_from_dict(table), solver_name=solver)
    row = {"seed": seed, "solver": solver}
    row.update(_metrics(run))
    row["safe"] = (
        row["collisions"] == 0
        and row["separation_violations"] == 0
        and row["table5_violations"] == 0
    )
    return row


def generated_seeds(
    n_fields: int, n_uav: int, n_obstacles: int, duration_s: float
) -> tuple[list[int], list[int]]:
    """The first ``n_fields`` seeds (from 0) whose field the generator can place, and the
    seeds it refused on the way (excluded, listed in the report)."""
    from swarmpc.framework.generator import generate_scenario

    kept: list[int] = []
    refused: list[int] = []
    seed = 0
    while len(kept) < n_fields:
        try:
            generate_scenario(n_uav, n_obstacles, seed=seed, duration_s=duration_s)
            kept.append(seed)
        except ConfigurationError:
            refused.append(seed)
        seed += 1
    return kept, refused


def safety_sweep(
    seeds: Sequence[int],
    solvers: Sequence[str],
    *,
    n_uav: int = 6,
    n_obstacles: int = 6,
    duration_s: float = 30.0,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`safety_task` for every (solver, seed)."""
    tasks = [(int(s), name) for name in solvers for s in seeds]
    cols = (
        [t[0] for t in tasks],
        [t[1] for t in tasks],
        [n_uav] * len(tasks),
        [n_obstacles] * len(tasks),
        [float(duration_s)] * len(tasks),
    )
    if executor is None:
        return [safety_task(*a) for a in zip(*cols, strict=True)]
    return list(executor.map(safety_task, *cols))


# --------------------------------------------------------------------------- reports
def _write(path: Path, text: str | bytes) -> None:
    from swarmpc.framework.results import atomic_write

    atomic_write(path, text)


def write_fault_report(rows: Sequence[dict], out: Path, command: str, rp: float) -> Path:
    """``faults.csv``, ``faults.png`` and ``faults.md`` in ``out``."""
    from swarmpc.validation.report import csv_text, md_table

    out.mkdir(parents=True, exist_ok=True)
    _write(out / "faults.csv", csv_text(FAULT_COLUMNS, rows))
    _fault_figure(rows, out / "faults.png", rp)
    body = [
        "# Communication-fault sweep",
        "",
        f"Command: `{command}`",
        "",
        f"One closed-loop run per cell; separation is violated below 2 R^p = {2 * rp:g} m.",
        "",
        md_table(
            [
                "loss",
                "delay (steps)",
                "min separation (m)",
                "separation violations",
                "collisions",
                "Table 5 violations",
                "formation error mean / final (m)",
                "plans lost",
            ],
            [
                [
                    f"{r['packet_loss']:g}",
                    r["delay_steps"],
                    f"{r['min_separation_m']:.2f}",
                    r["separation_violations"],
                    r["collisions"],
                    r["table5_violations"],
                    f"{r['formation_error_mean_m']:.2f} / {r['formation_error_final_m']:.2f}",
                    f"{r['plans_lost']} / {r['plans_sent']}",
                ]
                for r in rows
            ],
        ),
        "",
        "![fault sweep](faults.png)",
        "",
    ]
    _write(out / "faults.md", "\n".join(body))
    return out / "faults.md"


def _fault_figure(rows: Sequence[dict], path: Path, rp: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    delays = sorted({r["delay_steps"] for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for d in delays:
        mine = sorted((r for r in rows if r["delay_steps"] == d), key=lambda r: r["packet_loss"])
        x = [r["packet_loss"] for r in mine]
        axes[0].plot(x, [r["min_separation_m"] for r in mine], "o-", label=f"delay {d}")
        axes[1].plot(x, [r["formation_error_mean_m"] for r in mine], "o-", label=f"delay {d}")
    axes[0].axhline(2 * rp, color="k", ls="--", lw=1, label="2 R^p")
    axes[0].set_ylabel("min separation (m)")
    axes[1].set_ylabel("mean horizontal formation error (m)")
    for ax in axes:
        ax.set_xlabel("packet loss probability")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_safety_report(rows: Sequence[dict], out: Path, command: str) -> Path:
    """``safety.csv``, ``safety.json`` and ``safety.md`` in ``out``."""
    from swarmpc.validation.report import csv_text, md_table

    out.mkdir(parents=True, exist_ok=True)
    flown = [r for r in rows if "excluded" not in r]
    excluded = sorted({r["seed"] for r in rows if "excluded" in r})
    _write(out / "safety.csv", csv_text(SAFETY_COLUMNS, flown))
    summary: dict[str, Any] = {"excluded_seeds": excluded}
    lines = []
    for name in dict.fromkeys(r["solver"] for r in flown):
        mine = [r for r in flown if r["solver"] == name]
        failing = [r["seed"] for r in mine if not r["safe"]]
        share = 1.0 - len(failing) / len(mine) if mine else float("nan")
        summary[name] = {
            "runs": len(mine),
            "safe_share": share,
            "failing_seeds": failing,
            "collision_runs": sum(1 for r in mine if r["collisions"]),
            "separation_runs": sum(1 for r in mine if r["separation_violations"]),
            "table5_runs": sum(1 for r in mine if r["table5_violations"]),
            "min_clearance_m": float(min(r["min_clearance_m"] for r in mine)),
            "min_separation_m": float(min(r["min_separation_m"] for r in mine)),
        }
        s = summary[name]
        lines.append(
            [
                name,
                s["runs"],
                f"{100 * share:.1f} %",
                s["collision_runs"],
                s["separation_runs"],
                s["table5_runs"],
                f"{s['min_clearance_m']:.2f}",
                f"{s['min_separation_m']:.2f}",
                ", ".join(map(str, failing)) or "none",
            ]
        )
    _write(out / "safety.json", json.dumps(summary, indent=2))
    body = [
        "# Randomised safety sweep",
        "",
        f"Command: `{command}`",
        "",
        "Generated fields (swarmpc.framework.generator; every obstacle keeps >= R^p + 3 m from "
        "the leader's path, so the corridor is never blocked outright). Safe = no collision, "
        "no separation below 2 R^p, no Table 5 violation.",
        "",
        md_table(
            [
                "solver",
                "runs",
                "safe",
                "runs with collision",
                "runs with separation < 2 R^p",
                "runs with Table 5 violation",
                "min clearance (m)",
                "min separation (m)",
                "failing seeds",
            ],
            lines,
        ),
        "",
        f"Excluded seeds (generator could not place the field): {excluded or 'none'}",
        "",
    ]
    _write(out / "safety.md", "\n".join(body))
    return out / "safety.md"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m swarmpc.validation.sweeps safety [--seeds N] [--solvers a,b] [--out DIR]``."""
    from swarmpc.validation.executors import make_executor

    ap = argparse.ArgumentParser(prog="python -m swarmpc.validation.sweeps")
    ap.add_argument("sweep", choices=("safety",))
    ap.add_argument("--seeds", type=int, default=200, help="number of fields flown")
    ap.add_argument("--solvers", default="apcmpio,ipopt")
    ap.add_argument("--uavs", type=int, default=6)
    ap.add_argument("--obstacles", type=int, default=6)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default="validation/safety")
    args = ap.parse_args(argv)
    try:
        if args.seeds < 1:
            raise ConfigurationError(f"must be >= 1, got {args.seeds}", "--seeds")
        names = [s.strip() for s in args.solvers.split(",") if s.strip()]
        seeds, refused = generated_seeds(args.seeds, args.uavs, args.obstacles, args.duration)
        with make_executor(args.workers) as ex:
            rows = safety_sweep(
                seeds,
                names,
                n_uav=args.uavs,
                n_obstacles=args.obstacles,
                duration_s=args.duration,
                executor=ex,
            )
    except ConfigurationError as exc:
        print(f"swarmpc: error: {exc}", file=sys.stderr)
        return 2
    command = "python -m swarmpc.validation.sweeps " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    rows += [{"seed": s, "solver": "", "excluded": "generator refused"} for s in refused]
    path = write_safety_report(rows, Path(args.out), command)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

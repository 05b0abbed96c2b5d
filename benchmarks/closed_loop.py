"""Closed-loop benchmark: the paper mission's wall time, and per-step cost against swarm size.

0. ``startup``: fresh processes (``--startup-runs`` of each), each importing swarmpc and
   flying the first step of the paper scenario, with an empty disk cache of compiled kernels
   (``cold``: every kernel compiled) and with the cache that the cold process filled
   (``warm``: loaded; :mod:`swarmpc.framework.core.compile_cache`): wall time of the process up
   to its first control, median and spread, and their ratio.
1. ``paper``: the shipped paper scenario (6 UAVs, 100 s, 200 steps) with ``--solver``
   (default ``apcmpio``, Table 8 budget), after a warm-up run that pays the one-time costs
   (numba compilation, solver construction), reported apart as ``one_time_s``.
2. ``scaling``: generated scenarios (``swarmpc scenario generate``, seed 1, ``M = min(N / 10, 20)``
   obstacles) for N = 6, 12, 25, 50, 100, 200: the wall time of each of the first
   ``--steps`` closed-loop steps (median and spread), and per UAV, for each of the
   ``--modes`` (``coordination:workers``, default ``sequential:1``; e.g.
   ``sequential:1,synchronous:2`` measures ``mpc.coordination = "synchronous"`` on two threads
   beside the paper's sequential order in the same run, with the ratio to the first mode; a
   third field ``every-row``, e.g. ``sequential:1:every-row``, flies that mode with the
   search scoring every row, ``swarmpc.framework.core.problem.search_over_every_row``:
   the same flight without the kernel's ``SKIP_FAR_STEPS`` shortcuts).

Usage::

    python benchmarks/closed_loop.py [--json FILE] [--sizes 6,12,25] [--steps 6] [--plot PNG]
        [--startup-runs 3] [--skip-startup] [--skip-paper] [--modes sequential:1,synchronous:2]

``--json FILE`` writes ``{"startup": {"cold_s": [...], "warm_s": [...], "cold_median_s",
"warm_median_s", "ratio"}, "paper": {"solver", "sim_s", "wall_s", "realtime_factor",
"one_time_s", "solve_time_median_ms"}, "scaling": [{"n_uav", "step_wall_median_s",
"step_wall_p90_s", "per_uav_ms", "coordination", "workers", "ratio_to_first_mode"}, ...]}``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

_FIRST_STEP = """
import time
t0 = time.perf_counter()
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.framework.control.simulator import simulate
simulate(load_scenario(None, overrides=["scenario.duration_s=0.5"]), solver_name={solver!r})
print(time.perf_counter() - t0)
"""


def _first_step(solver: str, cache: str) -> float:
    """Wall time (s) of a fresh process: interpreter start, imports, the first paper step."""
    env = dict(os.environ, SWARMPC_CACHE_DIR=cache)
    env.pop("SWARMPC_CACHE", None)
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-c", _FIRST_STEP.format(solver=solver)],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    )
    return time.perf_counter() - t0


def _startup(solver: str, runs: int) -> dict:
    cold: list[float] = []
    warm: list[float] = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory(prefix="swarmpc-cache-") as cache:
            cold.append(_first_step(solver, cache))
            warm.append(_first_step(solver, cache))
    cm, wm = float(np.median(cold)), float(np.median(warm))
    return {
        "solver": solver,
        "cold_s": cold,
        "warm_s": warm,
        "cold_median_s": cm,
        "warm_median_s": wm,
        "ratio": cm / wm,
    }


def _paper(solver: str) -> dict:
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario

    t0 = time.perf_counter()
    simulate(load_scenario(None, overrides=["scenario.duration_s=1"]), solver_name=solver)
    one_time = time.perf_counter() - t0
    sc = load_scenario(None)
    t1 = time.perf_counter()
    run = simulate(sc, solver_name=solver)
    wall = time.perf_counter() - t1
    sim = run.steps_done * sc.dt
    return {
        "solver": solver,
        "sim_s": sim,
        "wall_s": wall,
        "realtime_factor": sim / wall,
        "one_time_s": one_time,
        "solve_time_median_ms": 1e3 * float(np.nanmedian(run.solve_time)),
    }


def _scaling(
    n: int, steps: int, solver: str, coordination: str, workers: int, every_row: bool = False
) -> dict:
    import contextlib

    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.core.problem import search_over_every_row
    from swarmpc.framework.io.generator import generate_scenario
    from swarmpc.framework.io.scenario import scenario_from_dict

    # M = N / 10 obstacles, at most 20 (the generator's gap rule limits the density)
    doc = generate_scenario(n, min(n // 10, 20), seed=1)
    doc["mpc"]["coordination"] = coordination
    sc = scenario_from_dict(doc)
    stamps: list[float] = []

    def on_step(k: int, _res) -> None:
        stamps.append(time.perf_counter())
        if k + 1 >= steps:
            raise KeyboardInterrupt  # simulate returns the completed steps

    start = time.perf_counter()
    with search_over_every_row() if every_row else contextlib.nullcontext():
        simulate(sc, solver_name=solver, on_step=on_step, workers=workers)
    walls = np.diff([start, *stamps])[1:]  # drop step 0 (new structures compile there)
    med = float(np.median(walls))
    return {
        "n_uav": n,
        "steps_timed": len(walls),
        "step_wall_median_s": med,
        "step_wall_p90_s": float(np.percentile(walls, 90)),
        "step_wall_min_s": float(walls.min()),
        "per_uav_ms": 1e3 * med / n,
        "coordination": coordination,
        "workers": workers,
        "search": "every row" if every_row else "shipped",
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solver", default="apcmpio")
    ap.add_argument("--sizes", default="6,12,25,50,100,200")
    ap.add_argument("--steps", type=int, default=6, help="closed-loop steps per size (>= 2)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--plot", default=None, help="write the per-UAV cost plot (PNG) here")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--skip-startup", action="store_true")
    ap.add_argument(
        "--modes",
        default="sequential:1",
        help="comma-separated coordination:workers pairs for the scaling table",
    )
    ap.add_argument("--startup-runs", type=int, default=3, help="cold / warm process pairs")
    args = ap.parse_args(argv)
    out: dict = {}
    if not args.skip_startup:
        out["startup"] = _startup(args.solver, max(args.startup_runs, 1))
        s = out["startup"]
        print(
            f"start-up to the first control ({s['solver']}, fresh process): cold cache "
            f"median {s['cold_median_s']:.1f} s (min {min(s['cold_s']):.1f}, max "
            f"{max(s['cold_s']):.1f}), warm cache median {s['warm_median_s']:.2f} s (min "
            f"{min(s['warm_s']):.2f}, max {max(s['warm_s']):.2f}); ratio {s['ratio']:.0f}x"
        )
        sys.stdout.flush()
    if not args.skip_paper:
        out["paper"] = _paper(args.solver)
        p = out["paper"]
        print(
            f"paper ({p['solver']}): {p['sim_s']:.0f} s simulated in {p['wall_s']:.1f} s "
            f"(real-time factor {p['realtime_factor']:.1f}); one-time {p['one_time_s']:.1f} s; "
            f"solve per UAV-step median {p['solve_time_median_ms']:.1f} ms"
        )
    out["scaling"] = []
    modes = []
    for m in args.modes.split(","):
        c, w, *rest = m.split(":")
        modes.append((c.strip(), int(w), rest == ["every-row"]))
    print(
        f"{'N':>5s} {'coordination':>13s} {'workers':>7s} {'search':>9s} {'step median s':>14s} "
        f"{'p90 s':>8s} {'per UAV ms':>11s} {'ratio':>6s}"
    )
    for n in [int(s) for s in args.sizes.split(",") if s.strip()]:
        first = None
        for coordination, workers, every in modes:
            r = _scaling(n, max(args.steps, 2), args.solver, coordination, workers, every)
            first = r["step_wall_median_s"] if first is None else first
            r["ratio_to_first_mode"] = r["step_wall_median_s"] / first
            out["scaling"].append(r)
            print(
                f"{n:5d} {coordination:>13s} {workers:7d} {r['search']:>9s} "
                f"{r['step_wall_median_s']:14.3f} {r['step_wall_p90_s']:8.3f} "
                f"{r['per_uav_ms']:11.2f} {r['ratio_to_first_mode']:6.2f}"
            )
            sys.stdout.flush()
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        for coordination, workers, every in modes:
            search = "every row" if every else "shipped"
            rows = [
                r
                for r in out["scaling"]
                if (r["coordination"], r["workers"], r["search"]) == (coordination, workers, search)
            ]
            ns = [r["n_uav"] for r in rows]
            tag = f"{coordination}, {workers} worker{'s' if workers > 1 else ''}"
            tag += ", every row scored" if every else ""
            line = ax.plot(ns, [r["per_uav_ms"] for r in rows], "o-", label=f"per UAV ({tag})")
            ax.plot(
                ns,
                [1e3 * r["step_wall_median_s"] for r in rows],
                "s--",
                color=line[0].get_color(),
                label=f"whole step ({tag})",
            )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("swarm size N")
        ax.set_ylabel("wall time per closed-loop step (ms)")
        ax.set_title(f"closed-loop cost per step ({args.solver})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.plot, dpi=120)
    return 0


if __name__ == "__main__":
    sys.exit(main())

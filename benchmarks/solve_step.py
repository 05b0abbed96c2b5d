"""Solve-step benchmark: MPC instances of the paper scenario solved by every solver.

Records the instances of a closed-loop paper run (driven by ``apcmpio``; open flight, obstacle
nearby and formation change instances alike), then solves each with every solver and prints,
per solver, the median / p95 / max wall time per instance and per UAV-step (the xy and z
subproblems of one UAV at one step together), with the one-time costs (numba compilation,
IPOPT ``nlpsol`` construction for every structure) measured apart, before the timed solves.

Usage::

    python benchmarks/solve_step.py [--every 4] [--solvers apcmpio,ipopt,...] [--json FILE]
                                    [--every-row]

``--json FILE`` writes ``{solver: {"median_ms", "p95_ms", "max_ms", "n",
"per_uav_step_median_ms", "one_time_s"}, "_meta": {...}}``.

``--every-row`` also solves every instance with each population solver's search scoring
every row (``swarmpc.framework.core.problem.search_over_every_row``, the search before the
shortcuts of the kernel's ``SKIP_FAR_STEPS``), alternating with the shipped search on the
same instance, and prints the per-instance time ratio and whether the plans are identical.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections import defaultdict

import numpy as np

DEFAULT_SOLVERS = ("apcmpio", "cmpio", "pio", "pso", "ipopt", "apcmpio+ipopt")
#: the paper's Table 9: APCMPIO runtime per UAV per step (s), range over the UAVs
PAPER_MS = (140.0, 230.0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=4, help="keep every N-th step's instances")
    ap.add_argument("--solvers", default=",".join(DEFAULT_SOLVERS))
    ap.add_argument("--json", default=None, help="write the figures to this file")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--every-row",
        action="store_true",
        help="also time the population searches scoring every row (same run)",
    )
    args = ap.parse_args(argv)

    from swarmpc.framework.core.problem import search_over_every_row as every_row
    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.solvers.population import PopulationSolver
    from swarmpc.validation.instances import record_instances
    from swarmpc.validation.same_instance import replay_solver

    names = [s.strip() for s in args.solvers.split(",") if s.strip()]
    sc = load_scenario(None)
    t0 = time.perf_counter()
    instances, _run = record_instances(sc, solver_name="apcmpio", every=args.every)
    print(
        f"recorded {len(instances)} instances from the paper run in "
        f"{time.perf_counter() - t0:.1f} s",
        file=sys.stderr,
    )
    out: dict = {}
    for j, name in enumerate(names):
        solver = replay_solver(name)
        # one-time costs: compile / build on the first instance of every structure
        t1 = time.perf_counter()
        seen = set()
        for inst in instances:
            key = (inst.problem.structure_key(), inst.part)
            if key not in seen:
                seen.add(key)
                solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
        paired = args.every_row and isinstance(solver, PopulationSolver)
        if paired:
            with every_row():
                for inst in instances:
                    solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
        one_time = time.perf_counter() - t1
        times, full_times, same = [], [], 0
        per_step: dict[tuple[int, int], float] = defaultdict(float)
        for inst in instances:
            rng = np.random.default_rng([args.seed, inst.index, j])
            ts = time.perf_counter()
            res = solver.solve(inst.problem, inst.warm_start, rng)
            dt = 1e3 * (time.perf_counter() - ts)
            times.append(dt)
            per_step[(inst.k, inst.uav)] += dt
            if paired:
                rng = np.random.default_rng([args.seed, inst.index, j])
                with every_row():
                    ts = time.perf_counter()
                    ref = solver.solve(inst.problem, inst.warm_start, rng)
                    full_times.append(1e3 * (time.perf_counter() - ts))
                same += bool(np.array_equal(res.U, ref.U) and res.fun == ref.fun)
        t = np.array(times)
        ps = np.array(list(per_step.values()))
        out[name] = {
            "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)),
            "max_ms": float(t.max()),
            "n": len(t),
            "per_uav_step_median_ms": float(np.median(ps)),
            "per_uav_step_p95_ms": float(np.percentile(ps, 95)),
            "one_time_s": one_time,
        }
        if paired:
            f = np.array(full_times)
            out[name]["every_row"] = {
                "median_ms": float(np.median(f)),
                "p95_ms": float(np.percentile(f, 95)),
                "ratio_median": float(np.median(t / f)),
                "ratio_p25_p75": [float(np.percentile(t / f, 25)), float(np.percentile(t / f, 75))],
                "identical_plans": same,
            }
    out["_meta"] = {
        "scenario": sc.name,
        "instances": len(instances),
        "every": args.every,
        "paper_per_uav_step_ms": list(PAPER_MS),
        "python": platform.python_version(),
        "machine": platform.machine(),
    }
    print(
        f"{'solver':15s} {'median ms':>10s} {'p95 ms':>8s} {'max ms':>8s} "
        f"{'UAV-step ms':>12s} {'one-time s':>11s}"
    )
    for name in names:
        r = out[name]
        print(
            f"{name:15s} {r['median_ms']:10.2f} {r['p95_ms']:8.2f} {r['max_ms']:8.1f} "
            f"{r['per_uav_step_median_ms']:12.2f} {r['one_time_s']:11.1f}"
        )
    print(f"paper (Table 9, APCMPIO per UAV per step): {PAPER_MS[0]:.0f}-{PAPER_MS[1]:.0f} ms")
    for name in names:
        f = out[name].get("every_row")
        if f:
            lo, hi = f["ratio_p25_p75"]
            print(
                f"{name}: every row scored {f['median_ms']:.2f} ms median "
                f"(p95 {f['p95_ms']:.2f}); shipped / every row per instance: median "
                f"{f['ratio_median']:.3f} (quartiles {lo:.3f}-{hi:.3f}); identical plans "
                f"{f['identical_plans']} of {out[name]['n']}"
            )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())

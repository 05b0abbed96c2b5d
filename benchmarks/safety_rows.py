"""What the safety rows and the safety layer cost: APCMPIO solve time per subproblem with
and without the rows, and closed-loop wall time per UAV-step with and without the layer.

The paper scenario's first ``--duration`` seconds are flown once per variant (the defaults;
one sub-step per step; no safety horizon; the paper's sample-only rows on N_p), every
subproblem the controllers build is recorded, and every ``--every``-th is solved again with
APCMPIO (the Table 8 budget), timed one by one in this process after a warm-up solve. Prints
the median and p95 per variant, the median row count, and the ratio of each median to the
paper rows' median (measured in the same run). Then the same seconds are flown in closed
loop with the defaults and with ``mpc.safety_layer = "off"`` (the planner's rows kept, no
certification of the applied plan and no manoeuvres), ``--repeats`` times each,
alternating; prints the median wall time per UAV-step of each and their ratio.

Usage::

    python benchmarks/safety_rows.py [--duration 12] [--every 3]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

VARIANTS = (
    ("defaults (the 9 s safety horizon, 4 sub-steps)", []),
    ("1 sub-step per step", ["mpc.clearance_substeps=1"]),
    ("no safety horizon (rows on N_p), 4 sub-steps", ["mpc.safety_horizon=0"]),
    (
        "paper rows (samples on N_p only)",
        ["mpc.safety_horizon=0", "mpc.clearance_substeps=0"],
    ),
)


def _record(overrides: list[str], duration: float) -> list[tuple]:
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario

    sc = load_scenario(None, overrides=[f"scenario.duration_s={duration:g}", *overrides])
    problems: list[tuple] = []
    simulate(sc, problem_hook=lambda p, meta: problems.append((p, meta["warm_start"])))
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=12.0, help="seconds of the paper run")
    ap.add_argument("--every", type=int, default=3, help="solve every n-th subproblem")
    ap.add_argument("--repeats", type=int, default=3, help="closed-loop flights per variant")
    args = ap.parse_args(argv)
    from swarmpc.framework.core.registry import solvers

    solver = solvers.get("apcmpio")()
    rng = np.random.default_rng(0)
    rows = []
    for label, overrides in VARIANTS:
        problems = _record(overrides, args.duration)[:: max(args.every, 1)]
        solver.solve(*problems[0], rng)  # compiled already by the run; one more warm-up
        times = []
        for p, warm in problems:
            t0 = time.perf_counter()
            solver.solve(p, warm, rng)
            times.append(time.perf_counter() - t0)
        ms = 1e3 * np.asarray(times)
        rows.append(
            (
                label,
                len(ms),
                np.median(ms),
                np.percentile(ms, 95),
                np.median([p.n_rows for p, _ in problems]),
            )
        )
        print(
            f"{label}: {len(ms)} subproblems, median {rows[-1][2]:.2f} ms, p95 "
            f"{rows[-1][3]:.2f} ms, median rows {rows[-1][4]:.0f}"
        )
        sys.stdout.flush()
    base = rows[-1][2]
    for label, _n, med, _p95, _r in rows:
        print(f"ratio to the paper rows: {label}: {med / base:.2f}")
    _layer_cost(args.duration, max(args.repeats, 1))
    return 0


def _layer_cost(duration: float, repeats: int) -> None:
    """Closed-loop wall time per UAV-step (s) with the safety layer on and off, printed."""
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario

    variants = (("safety layer on (default)", []), ("safety layer off", ["mpc.safety_layer=off"]))
    per: dict[str, list[float]] = {label: [] for label, _ in variants}
    for _ in range(repeats):
        for label, overrides in variants:
            sc = load_scenario(None, overrides=[f"scenario.duration_s={duration:g}", *overrides])
            res = simulate(sc)
            uav_steps = (res.states.shape[0] - 1) * res.states.shape[1]  # K steps x n UAVs
            per[label].append(res.wall_time / uav_steps)
    on, off = (float(np.median(per[label])) for label, _ in variants)
    for label, _ in variants:
        t = 1e3 * np.asarray(per[label])
        print(
            f"closed loop, {label}: median {np.median(t):.2f} ms per UAV-step "
            f"(min {t.min():.2f}, max {t.max():.2f}, {repeats} flights)"
        )
    print(f"ratio, safety layer on / off: {on / off:.2f}")


if __name__ == "__main__":
    sys.exit(main())

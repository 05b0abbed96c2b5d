"""What it costs to build IPOPT's NLP of one problem structure, and what the traced blocks save.

The first ``--duration`` seconds of a forest course (default ``validation/courses/forest_6.toml``)
are flown with APCMPIO and every subproblem is recorded; the ``--structures`` distinct padded
structures with the most rows are then built one by one in this process: the CasADi expression
traced with one ``casadi.Function`` per obstacle kind (the default of
:func:`swarmpc.framework.core.problem.symbolic_problem`) and traced element by element (the same
expression), then IPOPT's ``nlpsol`` on it. Prints per structure the row count and the times,
then the median and spread of each and the ratio of the two trace times (same run).

Usage::

    python benchmarks/ipopt_build.py [--course FILE] [--duration 6] [--structures 4]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--course", default="validation/courses/forest_6.toml")
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--structures", type=int, default=4)
    args = ap.parse_args(argv)

    import casadi as ca

    from swarmpc.framework.core.problem import padded, symbolic_problem
    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.validation.instances import record_instances

    sc = load_scenario(args.course, [f"scenario.duration_s={args.duration}"])
    instances, _ = record_instances(sc, solver_name="apcmpio")
    by_key: dict = {}
    for inst in instances:
        sp = padded(inst.problem)
        by_key.setdefault(sp.structure_key(), sp)
    chosen = sorted(by_key.values(), key=lambda p: -p.n_rows)[: args.structures]
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    rows = []
    print(f"{len(instances)} instances, {len(by_key)} structures; building {len(chosen)}")
    print("rows  obstacles  trace blocks (s)  trace element-wise (s)  nlpsol (s)")
    for sp in chosen:
        t0 = time.perf_counter()
        symbolic_problem(sp, traced_blocks=False)  # built and dropped: not cached
        t_slow = time.perf_counter() - t0
        t0 = time.perf_counter()
        fast = symbolic_problem(sp)
        t_fast = time.perf_counter() - t0
        t0 = time.perf_counter()
        ca.nlpsol("s", "ipopt", {"x": fast.x, "p": fast.p, "f": fast.f, "g": fast.g}, opts)
        t_nlp = time.perf_counter() - t0
        rows.append((t_fast, t_slow, t_nlp))
        n_obs = len(sp.clearance_kinds)
        print(f"{sp.n_rows:5d} {n_obs:9d} {t_fast:17.2f} {t_slow:23.2f} {t_nlp:11.2f}")
    a = np.array(rows)
    med = np.median(a, axis=0)
    for j, name in enumerate(("trace blocks", "trace element-wise", "nlpsol")):
        print(f"{name}: median {med[j]:.2f} s, range {a[:, j].min():.2f}-{a[:, j].max():.2f} s")
    print(f"element-wise / blocks trace time: median ratio {np.median(a[:, 1] / a[:, 0]):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

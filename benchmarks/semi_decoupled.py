"""The orders of the semi-decoupled solve (``mpc.semi_order``) on the paper's scenario.

For each order and seeds 0 .. ``--seeds`` - 1 the paper mission is flown with APCMPIO and
judged as ``swarmpc reproduce`` judges it: hexagon and triangle formed (every UAV within 1 m
of its slot, top view), the closed-loop total objective (the cost of eqs. 21-22 of every
applied plan, summed), the certificate and the safety layer's counts, and the solve time per
UAV-step. Prints per order the median and the range over the seeds.

Usage::

    python benchmarks/semi_decoupled.py [--seeds 10] [--orders xy_z,z_xy,leap_z_first,xy_z_xy]
        [--workers 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from typing import Any

import numpy as np


def judged_flight(overrides: list[str], solver: str, seed: int) -> dict[str, Any]:
    """The paper mission with the scenario ``overrides``, flown by ``solver`` with ``seed``,
    judged as ``swarmpc reproduce`` judges it (also used by ``fig22_study.py``).

    The overrides' ``solver.options.*`` apply to the scenario's solver, which is ``solver``.
    """
    from swarmpc.framework.analysis.metrics import run_metrics
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.validation.closed_loop import summarise_run

    sc = load_scenario(None, [f"solver.name={solver}", *overrides])
    t0 = time.perf_counter()
    run = simulate(sc, seed=seed)
    wall = time.perf_counter() - t0
    m = run_metrics(run)
    formed = {p["shape"]: p["formed_at"] for p in m.formed}
    return {
        "solver": solver,
        "seed": seed,
        "hexagon_s": formed.get("hexagon"),
        "triangle_s": formed.get("triangle"),
        "total_objective": summarise_run(run).metrics["total_objective"],
        "certified": bool(m.certificate["certified"]),
        "uncertified_steps": m.safety_layer["uncertified"],
        "manoeuvres": m.safety_layer["manoeuvres"],
        "formation_error_mean_m": m.formation_error_xy_mean_m,
        "solve_time_median_ms": 1e3 * m.solve_time_median_s,
        "wall_s": wall,
    }


def fly(order: str, seed: int) -> dict[str, Any]:
    """One paper mission with ``mpc.semi_order = order`` and ``seed`` (APCMPIO)."""
    return {"order": order, **judged_flight([f"mpc.semi_order={order}"], "apcmpio", seed)}


def _fly(args: tuple[str, int]) -> dict[str, Any]:
    return fly(*args)


def _stat(values: list[float | None]) -> str:
    got = [v for v in values if v is not None]
    never = len(values) - len(got)
    if not got:
        return f"never ({never})"
    text = f"{np.median(got):.6g} [{min(got):.6g}, {max(got):.6g}]"
    return text + (f", never in {never}" if never else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--orders", default="xy_z,z_xy,leap_z_first,xy_z_xy")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    orders = [o.strip() for o in a.orders.split(",") if o.strip()]
    tasks = [(o, s) for o in orders for s in range(a.seeds)]
    fly(orders[0], 0)  # compile in the parent: the forked workers inherit the kernels
    with multiprocessing.get_context("fork").Pool(a.workers) as pool:
        rows = pool.map(_fly, tasks, chunksize=1)
    print(f"paper scenario, apcmpio, seeds 0-{a.seeds - 1}: median [min, max] over the seeds")
    for o in orders:
        r = [x for x in rows if x["order"] == o]
        print(f"{o}:")
        for key in ("hexagon_s", "triangle_s", "total_objective", "formation_error_mean_m"):
            print(f"  {key:<24} {_stat([x[key] for x in r])}")
        print(f"  {'solve_time_median_ms':<24} {_stat([x['solve_time_median_ms'] for x in r])}")
        cert = sum(x["certified"] for x in r)
        unc = sum(x["uncertified_steps"] for x in r)
        man = sum(x["manoeuvres"] for x in r)
        print(f"  certified {cert}/{len(r)}, uncertified steps {unc}, manoeuvres {man}")
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump({"rows": rows, "seeds": a.seeds, "orders": orders}, fh, indent=2)


if __name__ == "__main__":
    main()

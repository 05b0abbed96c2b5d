"""Where IPOPT's time goes on the paper's MPC instances, and what its options change.

Instances: records the instances of a closed-loop paper run (driven by ``apcmpio``, every
``--every``-th step), then solves each once, warm-started from the closed loop's plan (no
multipliers), with the ``ipopt`` solver for every variant of ``--variants``, all in this
process. Prints per variant the median / p95 wall time per subproblem and, from IPOPT's own
timers (``nlpsol.stats()``), the median time per solve spent in the objective, the
constraints, their Jacobian and the Hessian of the Lagrangian, the iteration counts, and the
objective against the first variant's on the instances both solve feasibly. The first solve
of every problem structure (the ``nlpsol`` construction) is not timed.

Closed loop (``--closed-loop S``): flies the first S seconds of the paper mission with
``ipopt`` under every variant (each solve warm-started from the previous step's plan and
multipliers, as in a run) and prints the wall time per IPOPT call (median, p95, mean), the
iterations and the return statuses.

Variants: ``shipped`` (the defaults), ``former`` (IPOPT's own acceptable termination, no
relaxed rows, multipliers not used to initialise: the solver before 2026-12-23),
``limited-memory`` (the defaults with IPOPT's quasi-Newton Hessian), ``stall-1e-5`` (the
defaults with the stall rule's objective change at 1e-5 relative: tried, not kept).

Usage::

    python benchmarks/ipopt_profile.py [--every 40] [--closed-loop 10]
        [--variants shipped,former,limited-memory,stall-1e-5]
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from typing import Any

import numpy as np

from swarmpc.solvers.ipopt import IPOPT_ACCEPTABLE_DEFAULTS

#: variant name -> (``IpoptSolver`` options, extra ``nlpsol`` options)
VARIANTS: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "shipped": ({}, {}),
    "former": (
        {
            **IPOPT_ACCEPTABLE_DEFAULTS,
            "relax_tolerated_rows": False,
            "warm_start_init_point": False,
        },
        {"ipopt.acceptable_constr_viol_tol": 1e-2},
    ),
    "limited-memory": ({}, {"ipopt.hessian_approximation": "limited-memory"}),
    # the stall rule with the objective held to 1e-5 relative: tried on 2026-12-24 and not
    # kept (IpoptSolver's docstring)
    "stall-1e-5": ({"acceptable_obj_change_tol": 1e-5}, {}),
}
#: IPOPT's timers reported (``nlpsol.stats()`` keys)
TIMERS = ("t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
          "t_wall_nlp_hess_l")  # fmt: skip


class _Recording:
    """``casadi.nlpsol`` replaced by one that adds ``extra`` options and keeps the stats and
    the wall time of every call (a context manager; the solver module builds through
    ``casadi.nlpsol``)."""

    def __init__(self, extra: dict[str, Any]) -> None:
        self.extra = extra
        self.stats: list[dict[str, Any]] = []
        self.wall: list[float] = []

    def __enter__(self) -> _Recording:
        import casadi as ca

        self.build = build = ca.nlpsol
        rec = self

        class Recorded:
            def __init__(self, solver: Any) -> None:
                self.solver = solver

            def __call__(self, **kwargs: Any) -> Any:
                t0 = time.perf_counter()
                out = self.solver(**kwargs)
                rec.wall.append(1e3 * (time.perf_counter() - t0))
                rec.stats.append(self.solver.stats())
                return out

            def stats(self) -> dict[str, Any]:
                return self.solver.stats()

        ca.nlpsol = lambda name, plugin, nlp, opts: Recorded(
            build(name, plugin, nlp, {**opts, **rec.extra})
        )
        return self

    def __exit__(self, *exc: Any) -> None:
        import casadi as ca

        ca.nlpsol = self.build


def closed_loop(seconds: float, variant: tuple[dict, dict]) -> dict[str, Any]:
    """The first ``seconds`` of the paper mission flown with ``ipopt`` under ``variant``."""
    from swarmpc.framework.control.simulator import make_solver, simulate
    from swarmpc.framework.io.scenario import load_scenario

    options, extra = variant
    sc = load_scenario(None, [f"scenario.duration_s={seconds}"])
    with _Recording(extra) as rec:
        t0 = time.perf_counter()
        simulate(sc, solver=make_solver("ipopt", options))
        wall = time.perf_counter() - t0
    return {"run_s": wall, "wall_ms": np.array(rec.wall), "stats": rec.stats}


def profile(instances: list, variant: tuple[dict, dict]) -> dict[str, Any]:
    """Solve every instance once with ``ipopt`` under ``variant``; the wall times (ms), the
    costs (inf where infeasible) and IPOPT's timers of every solve after each structure's
    first."""
    from swarmpc.framework.control.simulator import make_solver

    options, extra = variant
    with _Recording(extra) as rec:
        # a new solver per variant (replay_solver's is cached per process, with its nlpsols);
        # configured as for instance replay: independent solves, no multiplier warm start
        solver = make_solver("ipopt", {**options, "warm_start_multipliers": False})
        seen = set()
        for inst in instances:  # build every structure first (not timed)
            key = (inst.problem.structure_key(), inst.part)
            if key not in seen:
                seen.add(key)
                solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
        rec.stats.clear()
        wall, cost = [], []
        for inst in instances:
            t0 = time.perf_counter()
            res = solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
            wall.append(1e3 * (time.perf_counter() - t0))
            cost.append(res.fun if res.feasible else np.inf)
    return {"wall_ms": np.array(wall), "cost": np.array(cost), "stats": rec.stats}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=40, help="keep every N-th step's instances")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument(
        "--closed-loop", type=float, default=0.0, help="also fly the first S s (0: skip)"
    )
    ap.add_argument("--skip-instances", action="store_true")
    args = ap.parse_args(argv)
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown or not names:
        ap.error(f"--variants: unknown {unknown} (allowed: {', '.join(VARIANTS)})")
    if args.every < 1:
        ap.error("--every: must be >= 1")
    if not (args.closed_loop >= 0.0):
        ap.error("--closed-loop: must be >= 0 (seconds)")
    if args.closed_loop > 0:
        print(f"closed loop: the first {args.closed_loop:g} s of the paper mission with ipopt")
        for name in names:
            got = closed_loop(args.closed_loop, VARIANTS[name])
            w, st = got["wall_ms"], got["stats"]
            iters = [s.get("iter_count", 0) for s in st]
            statuses = collections.Counter(str(s.get("return_status")) for s in st)
            print(f"{name}: run {got['run_s']:.1f} s, {len(w)} IPOPT calls, per call median "
                  f"{np.median(w):.1f} ms, p95 {np.percentile(w, 95):.1f} ms, mean "
                  f"{np.mean(w):.1f} ms; iterations median {np.median(iters):.0f}, mean "
                  f"{np.mean(iters):.1f}; {dict(statuses.most_common())}")  # fmt: skip
    if args.skip_instances:
        return 0

    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.validation.instances import record_instances

    instances, _run = record_instances(load_scenario(None), solver_name="apcmpio", every=args.every)
    print(f"{len(instances)} instances of the paper run (every {args.every}th step)")
    first_cost = None
    for name in names:
        got = profile(instances, VARIANTS[name])
        w, st = got["wall_ms"], got["stats"]
        if first_cost is None:
            first_cost = got["cost"]
        print(f"{name}: {len(st)} IPOPT calls over {len(w)} subproblems; per subproblem "
              f"median {np.median(w):.1f} ms, p95 {np.percentile(w, 95):.1f} ms")  # fmt: skip
        for key in TIMERS:
            vals = [1e3 * s.get(key, 0.0) for s in st]
            print(f"  {key[7:]:12s} median {np.median(vals):8.3f} ms per call")
        iters = [s.get("iter_count", 0) for s in st]
        print(f"  iterations   median {np.median(iters):.0f}, mean {np.mean(iters):.1f}")
        both = np.isfinite(got["cost"]) & np.isfinite(first_cost)
        rel = (got["cost"][both] - first_cost[both]) / np.maximum(np.abs(first_cost[both]), 1e-6)
        if name != names[0] and both.any():
            print(f"  objective against {names[0]} on the {both.sum()} instances both solve "
                  f"feasibly: median {np.median(rel):+.2e}, min {rel.min():+.2e}, max "
                  f"{rel.max():+.2e} (relative); feasible {np.isfinite(got['cost']).sum()} "
                  f"against {np.isfinite(first_cost).sum()}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

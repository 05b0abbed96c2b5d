"""Where IPOPT's time goes on the paper's MPC instances, and what its Hessian option changes.

Records the instances of a closed-loop paper run (driven by ``apcmpio``, every ``--every``-th
step), then solves each once, warm-started, with the ``ipopt`` solver for every variant of
``--variants`` (``exact``: the shipped exact Hessian; ``limited-memory``: IPOPT's quasi-Newton
approximation), all in this process. Prints per variant the median / p95 wall time per
subproblem and, from IPOPT's own timers (``nlpsol.stats()``), the median time per solve spent
in the objective, the constraints, their Jacobian and the Hessian of the Lagrangian, with the
iteration counts. The first solve of every problem structure (the ``nlpsol`` construction) is
not timed.

Usage::

    python benchmarks/ipopt_profile.py [--every 40] [--variants exact,limited-memory]
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

#: variant name -> extra ``nlpsol`` options
VARIANTS: dict[str, dict[str, Any]] = {
    "exact": {},
    "limited-memory": {"ipopt.hessian_approximation": "limited-memory"},
}
#: IPOPT's timers reported (``nlpsol.stats()`` keys)
TIMERS = ("t_wall_nlp_f", "t_wall_nlp_g", "t_wall_nlp_grad_f", "t_wall_nlp_jac_g",
          "t_wall_nlp_hess_l")  # fmt: skip


def profile(instances: list, extra: dict[str, Any]) -> dict[str, Any]:
    """Solve every instance once with ``ipopt`` built with ``extra`` options; the wall times
    (ms) and IPOPT's timers of every solve after each structure's first."""
    import casadi as ca

    from swarmpc.framework.control.simulator import make_solver

    build = ca.nlpsol
    stats: list[dict[str, Any]] = []

    class Recorded:
        """An ``nlpsol`` that keeps the stats of every call."""

        def __init__(self, solver: Any) -> None:
            self.solver = solver

        def __call__(self, **kwargs: Any) -> Any:
            out = self.solver(**kwargs)
            stats.append(self.solver.stats())
            return out

        def stats(self) -> dict[str, Any]:
            return self.solver.stats()

    def nlpsol(name: str, plugin: str, nlp: dict, opts: dict) -> Any:
        return Recorded(build(name, plugin, nlp, {**opts, **extra}))

    ca.nlpsol = nlpsol  # the solver module builds through casadi.nlpsol
    try:
        # a new solver per variant (replay_solver's is cached per process, with its nlpsols);
        # configured as for instance replay: independent solves, no multiplier warm start
        solver = make_solver("ipopt", {"warm_start_multipliers": False})
        seen = set()
        for inst in instances:  # build every structure first (not timed)
            key = (inst.problem.structure_key(), inst.part)
            if key not in seen:
                seen.add(key)
                solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
        stats.clear()
        wall = []
        for inst in instances:
            t0 = time.perf_counter()
            solver.solve(inst.problem, inst.warm_start, np.random.default_rng(0))
            wall.append(1e3 * (time.perf_counter() - t0))
    finally:
        ca.nlpsol = build
    return {"wall_ms": np.array(wall), "stats": stats}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--every", type=int, default=40, help="keep every N-th step's instances")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args(argv)
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown or not names:
        ap.error(f"--variants: unknown {unknown} (allowed: {', '.join(VARIANTS)})")
    if args.every < 1:
        ap.error("--every: must be >= 1")

    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.validation.instances import record_instances

    instances, _run = record_instances(load_scenario(None), solver_name="apcmpio", every=args.every)
    print(f"{len(instances)} instances of the paper run (every {args.every}th step)")
    for name in names:
        got = profile(instances, VARIANTS[name])
        w, st = got["wall_ms"], got["stats"]
        print(f"{name}: {len(st)} IPOPT calls over {len(w)} subproblems; per subproblem "
              f"median {np.median(w):.1f} ms, p95 {np.percentile(w, 95):.1f} ms")  # fmt: skip
        for key in TIMERS:
            vals = [1e3 * s.get(key, 0.0) for s in st]
            print(f"  {key[7:]:12s} median {np.median(vals):8.3f} ms per call")
        iters = [s.get("iter_count", 0) for s in st]
        print(f"  iterations   median {np.median(iters):.0f}, mean {np.mean(iters):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

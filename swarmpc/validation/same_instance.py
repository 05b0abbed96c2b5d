"""Same-instance comparison: recorded MPC instances re-solved by every solver.

For each recorded instance every solver under test solves the problem from the warm start
the closed loop gave it. The reference is the best cost found on the instance: by the solvers
under test and by IPOPT started from the warm start, from the hold-the-state plan and from
every solver's answer (a multi-start IPOPT). Costs and violations come from the shared problem
definition (:meth:`swarmpc.framework.core.problem.MPCProblem.evaluate`) whatever produced the plan.

Per instance and solver: cost, gap, total gap, violation, feasibility, fallback, status and
solve time. The gap is measured against the part of the cost the subproblem can change
(``gap_denominator = "free"``): a semi-decoupled subproblem leaves the other part of eqs.
21-22 to its fixed controls (:meth:`~swarmpc.framework.core.problem.MPCProblem.fixed_cost`, the
same for every plan of the instance), so with ``F`` that fixed part

``gap = (J - J_best) / max(|J_best - F|, gap_epsilon)``, and
``gap_total = (J - J_best) / max(|J_best|, gap_epsilon)`` beside it,

over feasible answers only. One feasibility tolerance holds for every answer: the problem's
shared ``feasibility_tolerance`` (summed violation), which is also the multi-start IPOPT
reference's ``constr_viol_tol``, so a row that the fixed controls alone violate by less than
the tolerance does not make IPOPT declare the instance infeasible. Counts per solver:

``infeasible_instances``
    instances where a feasible plan is known but the solver's answer is infeasible;
``hard_violations``
    instances where the solver's answer violates a hard constraint at all.

Each instance is an independent task (:func:`solve_instance`), so the comparison runs on any
:class:`concurrent.futures.Executor` with identical results: solvers are built per process
and every random draw is seeded by (seed, instance index, solver position).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from swarmpc.framework.control.simulator import make_solver
from swarmpc.framework.core.problem import deb_better
from swarmpc.framework.core.protocols import Solver
from swarmpc.solvers.ipopt import IPOPT_ACCEPTABLE_DEFAULTS, IpoptSolver
from swarmpc.validation.instances import PHASES, Instance

#: name of the multi-start IPOPT reference in the result rows
REFERENCE = "reference"
_SOLVERS: dict[tuple, Solver] = {}


def replay_solver(name: str, options: Mapping[str, Any] | None = None) -> Solver:
    """The registered solver ``name`` with ``options`` configured for instance replay (cached
    per process and options).

    IPOPT's multiplier warm start carries state from one solve of a UAV to the next in the
    closed loop; replayed instances are independent, so it is switched off.
    """
    opts = dict(options or {})
    key = ("solver", name, repr(sorted(opts.items())))
    if key not in _SOLVERS:
        if name == "ipopt":
            opts["warm_start_multipliers"] = False
        _SOLVERS[key] = make_solver(name, opts)
    return _SOLVERS[key]


def reference_solver(tolerance: float = 1e-6) -> Solver:
    """IPOPT as used for the multi-start reference: no retries, its constraint tolerance
    the shared feasibility ``tolerance`` (summed violation, so never looser than it), and
    IPOPT's own acceptable termination (:data:`~swarmpc.solvers.ipopt.IPOPT_ACCEPTABLE_DEFAULTS`,
    stricter than the stall rule the closed-loop solver stops on) and its own cold start of
    the interior point from every starting plan (no ``warm_start_init_point``)."""
    key = ("reference", float(tolerance))
    if key not in _SOLVERS:
        _SOLVERS[key] = IpoptSolver(
            **IPOPT_ACCEPTABLE_DEFAULTS,
            warm_start_init_point=False,
            warm_start_multipliers=False,
            retry_cold=False,
            max_iter=500,
            max_wall_time=60.0,
            constr_viol_tol=float(tolerance),
        )
    return _SOLVERS[key]


def _row(inst: Instance, solver: str, res: Any) -> dict[str, Any]:
    ev = inst.problem.evaluate(res.U)
    return {
        "instance": inst.index,
        "k": inst.k,
        "t": inst.t,
        "uav": inst.uav,
        "part": inst.part,
        "phase": inst.phase,
        "solver": solver,
        "cost": float(res.fun),
        "fixed_cost": inst.problem.fixed_cost(ev),
        "violation": float(res.violation),
        "feasible": bool(res.feasible),
        "fallback": res.fallback or "",
        "status": str(res.status),
        "time_ms": 1e3 * float(res.wall_time),
    }


def solve_instance(
    inst: Instance,
    solver_names: Sequence[str],
    seed: int = 0,
    gap_epsilon: float = 1e-6,
    options: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """Solve one instance with every solver and the reference; rows with gaps filled in.

    Parameters
    ----------
    inst
        The recorded instance.
    solver_names
        Registered solver names under test.
    seed
        Seed of the random draws (with the instance index and the solver position).
    gap_epsilon
        Floor of the gaps' denominators.
    options
        Options per solver name (e.g. the scenario's ``[solver.options]`` for its
        ``solver.name``, as the closed loop uses them); a solver not named here runs with its
        defaults.

    Returns
    -------
    list of dict
        One row per solver, then the reference row (``solver == "reference"``); ``gap``
        against the free part of the cost, ``gap_total`` against the whole cost (module
        docstring), ``fixed_cost`` the fixed part of each answer's cost.
    """
    p = inst.problem
    rows, plans = [], [inst.warm_start, p.hold_plan()]
    for j, name in enumerate(solver_names):
        rng = np.random.default_rng([seed, inst.index, j])
        res = replay_solver(name, (options or {}).get(name)).solve(p, inst.warm_start, rng)
        rows.append(_row(inst, name, res))
        plans.append(res.U)
    ref = reference_solver(p.feasibility_tolerance)
    best = None
    for U in plans:
        r = ref.solve(p, U, np.random.default_rng(0))
        if best is None or deb_better(r, best):
            best = r
    ref_row = _row(inst, REFERENCE, best)
    feasible = [r for r in rows + [ref_row] if r["feasible"]]
    best_row = min(feasible, key=lambda r: r["cost"]) if feasible else None
    j_best = best_row["cost"] if best_row is not None else float("nan")
    free_best = j_best - best_row["fixed_cost"] if best_row is not None else float("nan")
    for r in rows + [ref_row]:
        r["best_cost"] = j_best
        ok = r["feasible"] and np.isfinite(j_best)
        diff = r["cost"] - j_best
        r["gap"] = diff / max(abs(free_best), gap_epsilon) if ok else float("nan")
        r["gap_total"] = diff / max(abs(j_best), gap_epsilon) if ok else float("nan")
    return rows + [ref_row]


def compare(
    instances: Iterable[Instance],
    solver_names: Sequence[str],
    *,
    seed: int = 0,
    executor: Executor | None = None,
    chunksize: int = 8,
    options: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`solve_instance` over all ``instances`` (in instance order).

    ``executor``: any :class:`concurrent.futures.Executor` (process pool, Dask's
    ``client.get_executor()``); None runs in this process. ``options``: per solver name, as
    in :func:`solve_instance`.
    """
    opts = {k: dict(v) for k, v in (options or {}).items()}
    task = functools.partial(
        solve_instance, solver_names=tuple(solver_names), seed=seed, options=opts or None
    )
    insts = list(instances)
    if executor is None:
        parts = map(task, insts)
    else:
        try:
            parts = executor.map(task, insts, chunksize=chunksize)
        except TypeError:  # executors without chunksize
            parts = executor.map(task, insts)
    return [row for part in parts for row in part]


def _stats(values: np.ndarray) -> dict[str, float]:
    if len(values) == 0:
        return {k: float("nan") for k in ("median", "p90", "p95", "p99", "max")}
    q = np.percentile(values, [50, 90, 95, 99, 100])
    return dict(zip(("median", "p90", "p95", "p99", "max"), (float(v) for v in q), strict=True))


def summarise(rows: Sequence[dict[str, Any]], tolerance: float = 1e-6) -> dict[str, Any]:
    """Per solver (and per phase): gap distribution, infeasibility counts, solve time.

    Returns the ``validation.json`` layout: ``{"instances": N, "gap_denominator": "free",
    "feasibility_tolerance": tolerance, "<solver>": {"n", "n_gaps", "gap_median",
    "gap_p90", "gap_p95", "gap_p99", "gap_max", "gap_total_median", ..., "gap_total_max",
    "infeasible_instances", "hard_violations", "time_median_ms", "time_p95_ms",
    "by_phase": {phase: {...}}}}``; gaps are fractions, ``n_gaps`` counts the answers with
    a gap (feasible, where a feasible plan is known) of the ``n`` instances.
    """
    n = len({r["instance"] for r in rows})
    out: dict[str, Any] = {
        "instances": n,
        "gap_denominator": "free",
        "feasibility_tolerance": float(tolerance),
    }
    for name in dict.fromkeys(r["solver"] for r in rows):
        mine = [r for r in rows if r["solver"] == name]
        out[name] = _solver_summary(mine, tolerance)
        out[name]["by_phase"] = {
            ph: _solver_summary([r for r in mine if r["phase"] == ph], tolerance)
            for ph in PHASES
            if any(r["phase"] == ph for r in mine)
        }
    return out


def _solver_summary(rows: Sequence[dict[str, Any]], tolerance: float) -> dict[str, Any]:
    gaps = np.array([r["gap"] for r in rows if np.isfinite(r["gap"])])
    totals = np.array([r["gap_total"] for r in rows if np.isfinite(r["gap_total"])])
    times = np.array([r["time_ms"] for r in rows])
    return {
        "n": len(rows),
        "n_gaps": len(gaps),
        **{f"gap_{k}": v for k, v in _stats(gaps).items()},
        **{f"gap_total_{k}": v for k, v in _stats(totals).items()},
        "infeasible_instances": int(
            sum(1 for r in rows if not r["feasible"] and np.isfinite(r["best_cost"]))
        ),
        "hard_violations": int(sum(1 for r in rows if r["violation"] > tolerance)),
        "time_median_ms": float(np.median(times)) if len(times) else float("nan"),
        "time_p95_ms": float(np.percentile(times, 95)) if len(times) else float("nan"),
    }

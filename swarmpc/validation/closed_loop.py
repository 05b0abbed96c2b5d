"""Closed-loop comparison of solvers over seeds (the paper's Figs. 21-22).

Every (solver, seed) pair drives the swarm through the whole scenario with
:func:`swarmpc.framework.control.simulator.simulate`; each run is an independent task
(:func:`closed_loop_task`, a pure function of scenario, solver name and seed) submitted to any
:class:`concurrent.futures.Executor`. A task returns a :class:`LoopRun`, only the small arrays
and figures of the run, so that sending it back from a worker process is cheap:

objective per step
    J(k) = sum over UAVs of the shared-definition cost of the applied plan (the recorded
    ``cost`` array of the run, eqs. 21-22 per UAV), shape (K,); its sum over the steps is the
    run's total objective (the paper's Fig. 22 plots J(k) averaged over 20 runs).
solve time per step
    Mean over UAVs of the solve wall time at step k (s), shape (K,) (the paper's Fig. 21).
metrics
    From :func:`swarmpc.framework.analysis.metrics.run_metrics`: formation error, minimum separation
    and clearance, Table-5 violations, collisions, plus the number of applied plans that
    violate a hard constraint and the status / fallback counts.

:func:`aggregate` gives, per solver, the mean and the spread (sample standard deviation,
ddof = 1; 0 for a single seed) across seeds of each figure, and the mean curves per step.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future
from typing import Any

import numpy as np

from swarmpc.framework.analysis.metrics import run_metrics
from swarmpc.framework.control.simulator import simulate
from swarmpc.validation.executors import SerialExecutor

#: violation above which an applied plan counts as violating a hard constraint (as in
#: :func:`swarmpc.validation.same_instance.summarise`)
VIOLATION_TOLERANCE = 1e-6

#: scalar figures of a run: (column, meaning) -- the closed_loop.csv columns after solver, seed
METRICS: dict[str, str] = {
    "steps": "completed MPC steps",
    "total_objective": "sum over steps and UAVs of the applied plans' cost",
    "solve_time_mean_ms": "mean solve time per UAV and step (ms, step 0 excluded)",
    "solve_time_max_ms": "largest solve time (ms, step 0 excluded)",
    "formation_error_xy_mean_m": "mean horizontal slot error (m)",
    "formation_error_xy_max_m": "largest horizontal slot error (m)",
    "formation_error_xy_final_m": "largest horizontal slot error at the end (m)",
    "formation_error_z_max_m": "largest vertical slot error (m)",
    "min_separation_m": "smallest UAV-UAV distance (m)",
    "separation_violations": "samples with a UAV pair closer than 2 R^p",
    "min_clearance_m": "smallest obstacle clearance (m)",
    "protection_zone_intrusions": "samples with an obstacle clearance below R^p",
    "collisions": "samples inside an obstacle",
    "table5_violations": "samples outside the Table 5 bounds and rates",
    "violating_plans": "applied plans violating a hard constraint",
    "plan_violation_max": "largest hard-constraint violation of an applied plan",
    "fallbacks": "solves that fell back (any fallback)",
    "wall_time_s": "wall time of the run (s)",
}
#: columns that measure time (they differ from run to run; excluded from identity checks)
TIME_COLUMNS = ("solve_time_mean_ms", "solve_time_max_ms", "wall_time_s")


@dataclasses.dataclass
class LoopRun:
    """The figures of one closed-loop run (small enough to send between processes).

    Attributes
    ----------
    solver, seed
        What drove the run.
    times
        t_k of the steps (s), shape (K,).
    objective
        J(k), the sum over UAVs of the applied plans' cost, shape (K,).
    solve_time
        Mean over UAVs of the solve wall time at step k (s), shape (K,).
    metrics
        The scalar figures of :data:`METRICS`.
    status_counts, fallback_counts
        Solver status and fallback counts over all steps and UAVs.
    """

    solver: str
    seed: int
    times: np.ndarray
    objective: np.ndarray
    solve_time: np.ndarray
    metrics: dict[str, float]
    status_counts: dict[str, int]
    fallback_counts: dict[str, int]

    def row(self) -> dict[str, Any]:
        """The closed_loop.csv row: solver, seed, the :data:`METRICS`, the counts."""
        return {
            "solver": self.solver,
            "seed": self.seed,
            **{k: self.metrics[k] for k in METRICS},
            "status_counts": _counts_text(self.status_counts),
            "fallback_counts": _counts_text(self.fallback_counts),
        }


def _counts_text(counts: Mapping[str, int]) -> str:
    return "; ".join(f"{k}={v}" for k, v in sorted(counts.items()))


def summarise_run(run: Any) -> LoopRun:
    """The :class:`LoopRun` of a :class:`~swarmpc.framework.control.simulator.RunResult`.

    Raises
    ------
    KeyboardInterrupt
        The run was interrupted (a partial run is not a sample of the comparison).
    """
    if run.interrupted:
        raise KeyboardInterrupt
    K = run.steps_done
    objective = run.cost[:K].sum(axis=1)  # (K,)
    times = run.solve_time[:K]  # (K, n_uav), s
    later = times[1:] if K > 1 else times  # step 0 includes the one-time compilation
    m = run_metrics(run)
    f = m.safety
    violating = int(np.sum(run.violation[:K] > VIOLATION_TOLERANCE))
    metrics = {
        "steps": K,
        "total_objective": float(objective.sum()),
        "solve_time_mean_ms": 1e3 * float(np.mean(later)) if K else float("nan"),
        "solve_time_max_ms": 1e3 * float(np.max(later)) if K else float("nan"),
        "formation_error_xy_mean_m": m.formation_error_xy_mean_m,
        "formation_error_xy_max_m": m.formation_error_xy_max_m,
        "formation_error_xy_final_m": m.formation_error_xy_final_m,
        "formation_error_z_max_m": m.formation_error_z_max_m,
        "min_separation_m": f.min_separation_m,
        "separation_violations": f.separation_violations,
        "min_clearance_m": f.min_clearance_m if f.min_clearance_m is not None else np.inf,
        "protection_zone_intrusions": f.protection_zone_intrusions,
        "collisions": f.collisions,
        "table5_violations": f.table5_violations["total"],
        "violating_plans": violating,
        "plan_violation_max": m.plan_violation_max,
        "fallbacks": int(sum(m.fallback_counts.values())),
        "wall_time_s": float(run.wall_time),
    }
    return LoopRun(
        solver=run.solver_name,
        seed=int(run.seed),
        times=np.array(run.times[:K], dtype=float),
        objective=np.asarray(objective, dtype=float),
        solve_time=times.mean(axis=1),
        metrics=metrics,
        status_counts=dict(m.status_counts),
        fallback_counts=dict(m.fallback_counts),
    )


def closed_loop_task(scenario: Any, solver_name: str, seed: int) -> LoopRun:
    """Run the closed loop of ``scenario`` with ``solver_name`` and ``seed``; its figures."""
    return summarise_run(simulate(scenario, solver_name=solver_name, seed=seed))


def run_closed_loop(
    scenario: Any,
    solver_names: Sequence[str],
    seeds: Iterable[int],
    *,
    executor: Executor | None = None,
    known: Mapping[tuple[str, int], LoopRun] | None = None,
    on_done: Callable[[LoopRun], None] | None = None,
) -> list[LoopRun]:
    """Every (solver, seed) run, in solver then seed order.

    Parameters
    ----------
    scenario
        A loaded scenario (pickled to the workers).
    solver_names
        Registered solver names.
    seeds
        The seeds (the paper's protocol: 0 .. 19).
    executor
        Any :class:`concurrent.futures.Executor`; None runs in this process.
    known
        Runs already done, by (solver, seed) (e.g. the recording run); not run again.
    on_done
        Called with each run as it completes (progress), in completion order.
    """
    ex = executor if executor is not None else SerialExecutor()
    known = dict(known or {})
    pairs = [(name, int(s)) for name in solver_names for s in seeds]
    futures: dict[tuple[str, int], Future] = {}

    def notify(fut: Future) -> None:
        if on_done is not None and not fut.cancelled() and fut.exception() is None:
            on_done(fut.result())

    for pair in pairs:
        if pair in known or pair in futures:
            continue
        fut = ex.submit(closed_loop_task, scenario, *pair)
        fut.add_done_callback(notify)
        futures[pair] = fut
    done = {pair: fut.result() for pair, fut in futures.items()}
    return [known[p] if p in known else done[p] for p in pairs]


def _spread(values: np.ndarray) -> float:
    return float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def aggregate(runs: Sequence[LoopRun]) -> dict[str, dict[str, Any]]:
    """Per solver (in first-appearance order): mean / std / min / max / sum across seeds.

    Returns
    -------
    dict
        ``{solver: {"seeds": n, <metric>: {"mean", "std", "min", "max", "total"},
        "times": (K,), "objective_per_step_mean": (K,), "objective_per_step_std": (K,),
        "objective_per_step_min": (K,), "objective_per_step_max": (K,),
        "solve_time_per_step_mean_ms": (K,)}}`` with one ``<metric>`` per key of
        :data:`METRICS` (``total`` is the sum over seeds, ``std`` has ddof = 1 and is 0 for
        one seed); the per-step arrays as lists.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r.solver for r in runs):
        mine = [r for r in runs if r.solver == name]
        entry: dict[str, Any] = {"seeds": len(mine)}
        for key in METRICS:
            v = np.array([r.metrics[key] for r in mine], dtype=float)
            entry[key] = {
                "mean": float(np.mean(v)),
                "std": _spread(v),
                "min": float(np.min(v)),
                "max": float(np.max(v)),
                "total": float(np.sum(v)),
            }
        K = min(len(r.objective) for r in mine)
        obj = np.array([r.objective[:K] for r in mine])  # (seeds, K)
        st = np.array([r.solve_time[:K] for r in mine])
        entry["times"] = mine[0].times[:K].tolist()
        entry["objective_per_step_mean"] = obj.mean(axis=0).tolist()
        entry["objective_per_step_std"] = (
            obj.std(axis=0, ddof=1) if len(mine) > 1 else np.zeros(K)
        ).tolist()
        entry["objective_per_step_min"] = obj.min(axis=0).tolist()
        entry["objective_per_step_max"] = obj.max(axis=0).tolist()
        entry["solve_time_per_step_mean_ms"] = (1e3 * st.mean(axis=0)).tolist()
        out[name] = entry
    return out

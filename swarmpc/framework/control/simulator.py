"""Closed-loop simulation of a scenario: leader, formation schedule, model, controller."""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmpc.framework.control.controller import SwarmController, UAVRecord
from swarmpc.framework.control.holding import LeaderHold, leader_states
from swarmpc.framework.control.uav_controller import reference_rows
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.protocols import Solver
from swarmpc.framework.core.registry import solvers
from swarmpc.framework.mission.formation import desired_states

log = logging.getLogger(__name__)


@dataclasses.dataclass
class RunResult:
    """Everything recorded by a closed-loop run (arrays indexed [k, uav, ...]).

    Attributes
    ----------
    times
        t_k = k dt, shape (K + 1,).
    states
        X(k), shape (K + 1, n_uav, n_x).
    controls
        U(k) applied on [k, k+1), shape (K, n_uav, n_u).
    reference
        Desired x, y, z, psi at k, shape (K + 1, n_uav, 4).
    leader
        Virtual leader states, shape (K + 1, n_x).
    horizon, priority
        N_p and priority rank per step, shape (K, n_uav).
    cost, violation, solve_time
        Shared-definition cost and violation of the applied plan, solve wall time (s),
        shape (K, n_uav).
    status, fallback
        Per step and UAV (lists of lists of str / None).
    safety
        The safety layer's verdict per step and UAV (:attr:`UAVRecord.safety`: None,
        ``"manoeuvre:<name>"`` or ``"uncertified"``).
    active
        Active obstacle terms per step and UAV: list of lists of (name, mode).
    steps_done
        Number of completed steps (K unless interrupted).
    """

    scenario: Any
    solver_name: str
    seed: int
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    reference: np.ndarray
    leader: np.ndarray
    horizon: np.ndarray
    priority: np.ndarray
    cost: np.ndarray
    violation: np.ndarray
    solve_time: np.ndarray
    status: list
    fallback: list
    active: list
    steps_done: int = 0
    wall_time: float = 0.0
    first_step_time: float = 0.0
    interrupted: bool = False
    #: communication statistics of a run with faults: plans sent and lost
    comm: dict | None = None
    safety: list = dataclasses.field(default_factory=list)
    #: what the blocked-path rule did (swarmpc.framework.control.holding; None: the
    #: leader's path is not blocked, or the rule is off)
    leader_hold: LeaderHold | None = None


def make_solver(name: str, options: dict[str, Any] | None = None) -> Solver:
    """Instantiate the registered solver ``name`` with ``options`` (ConfigurationError on
    unknown option names)."""
    cls = solvers.get(name)
    try:
        return cls(**(options or {}))
    except TypeError as exc:
        fields = [f.name for f in dataclasses.fields(cls)] if dataclasses.is_dataclass(cls) else []
        raise ConfigurationError(
            f"bad option for solver '{name}' ({exc}); allowed: {', '.join(fields)}",
            "solver.options",
        ) from None


def simulate(
    scenario: Any,
    *,
    solver: Solver | None = None,
    solver_name: str | None = None,
    seed: int | None = None,
    on_step: Callable[[int, RunResult], None] | None = None,
    problem_hook: Callable[[Any, dict[str, Any]], None] | None = None,
    workers: int = 1,
) -> RunResult:
    """Run the closed loop of ``scenario``.

    Parameters
    ----------
    scenario
        A loaded :class:`swarmpc.framework.io.scenario.Scenario`.
    solver, solver_name
        Solver instance, or registered name (default: the scenario's, with its options).
    seed
        Seed (default: the scenario's).
    on_step
        Called after every completed step with (k, partial result), e.g. for a progress bar
        or incremental writing. A ``KeyboardInterrupt`` stops the run after the last completed
        step; the partial result is returned with ``interrupted=True``.
    """
    sc = scenario
    name = solver_name or (solver.name if solver is not None else sc.solver_name)
    if solver is None:
        opts = sc.solver_options if name == sc.solver_name else {}
        if not opts and sc.solver_options:
            # the scenario's options belong to its own solver: never applied to another one,
            # and never dropped without a word
            log.warning(
                "solver.options (%s) are for solver '%s' (solver.name), not for '%s', which "
                "runs with its defaults; set solver.name=%s to give '%s' options",
                ", ".join(sorted(sc.solver_options)),
                sc.solver_name,
                name,
                name,
                name,
            )
        solver = make_solver(name, opts)
    seed = sc.seed if seed is None else int(seed)
    model, dt, n, K = sc.model, sc.dt, sc.n_uav, sc.n_steps
    ctrl = SwarmController(
        model=model,
        obstacles=sc.obstacles,
        settings=sc.mpc,
        solver=solver,
        dt=dt,
        seed=seed,
        problem_hook=problem_hook,
        workers=workers,
        faults=getattr(sc, "faults", None),
        workspace=getattr(sc, "workspace", None),
    )
    # the MPC uses hmax + 1 rows; walls and groups look further ahead (reference_rows)
    rows = reference_rows(sc.mpc, model, dt)
    # the leader's path, held on a circle before a structure it runs into (mpc.blocked_reference)
    leader, offsets, hold = leader_states(sc, K + rows)  # (T, 6), (T, n, 3)
    if hold is not None:
        log.warning("%s", hold.describe())
    des = desired_states(leader, offsets)  # (T, n, 4)
    nx, nu = model.n_x, model.n_u
    res = RunResult(
        scenario=sc,
        solver_name=name,
        seed=seed,
        times=dt * np.arange(K + 1),
        states=np.full((K + 1, n, nx), np.nan),
        controls=np.full((K, n, nu), np.nan),
        reference=des[: K + 1].copy(),
        leader=leader[: K + 1].copy(),
        horizon=np.zeros((K, n), dtype=int),
        priority=np.zeros((K, n), dtype=int),
        cost=np.full((K, n), np.nan),
        violation=np.full((K, n), np.nan),
        solve_time=np.full((K, n), np.nan),
        status=[],
        fallback=[],
        active=[],
        leader_hold=hold,
    )
    res.states[0] = sc.initial_states
    t_start = time.perf_counter()
    try:
        for k in range(K):
            ref = np.transpose(des[k : k + rows], (1, 0, 2))  # (n, rows, 4)
            t_step = time.perf_counter()
            recs: list[UAVRecord] = ctrl.step(k, res.states[k], ref, leader[k])
            if k == 0:
                res.first_step_time = time.perf_counter() - t_step
            U = np.array([r.control for r in recs])
            res.controls[k] = U
            res.states[k + 1] = model.step_batch(res.states[k], U, dt)
            res.horizon[k] = [r.horizon for r in recs]
            res.priority[k] = [r.priority for r in recs]
            res.cost[k] = [r.cost for r in recs]
            res.violation[k] = [r.violation for r in recs]
            res.solve_time[k] = [r.solve_time for r in recs]
            res.status.append([r.status for r in recs])
            res.fallback.append([r.fallback for r in recs])
            res.safety.append([r.safety for r in recs])
            res.active.append([r.active for r in recs])
            res.steps_done = k + 1
            if on_step is not None:
                on_step(k, res)
    except KeyboardInterrupt:
        res.interrupted = True
    finally:
        ctrl.close()
    if ctrl.channel is not None:
        res.comm = {"sent": ctrl.channel.sent, "lost": ctrl.channel.lost}
    res.wall_time = time.perf_counter() - t_start
    return res

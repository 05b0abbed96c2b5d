"""Swarm MPC controller (sections 3-4 of the paper): a loop over single-UAV controllers.

Per step: every UAV's :class:`~swarmpc.framework.control.uav_controller.PriorityClaim` from the
state at k, the priority agreement of section 3.3, then the UAVs solved in priority order, each
against the plans of the higher-priority UAVs that can interact with it.

Interaction: UAV i depends on a higher-priority UAV j when they are within
``2 N_p,max step_reach + interaction_distance`` of each other at k (each moves at most
``step_reach`` per sample, so farther plans are culled by the per-UAV test anyway). The
candidates come from a k-d tree (:class:`scipy.spatial.cKDTree`), so the step grows about
linearly in N. UAVs are grouped into waves (a UAV's wave follows those of all its
dependencies); the UAVs of one wave do not depend on each other and are solved concurrently
when ``workers > 1``. Every UAV sees exactly the plans it would see one after the other, and
its random draws are seeded by (seed, k, uav), so the result is identical for any
``workers``. The per-UAV work (the
horizon switch of eq. 23, problem assembly, solve and the fallback chain) is
:class:`~swarmpc.framework.control.uav_controller.UAVController`'s; a distributed stack runs the
same controllers, one per node. No global state, no printing.

``mpc.coordination = "synchronous"`` replaces the priority order within a step: every UAV
solves against the plans of the previous sample, the higher-priority ones kept the one-step
stale-plan margin away (docs/safety.md, "Synchronous coordination"), so all UAVs of a step
form one wave.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from swarmpc.framework.control.priority import hold_order
from swarmpc.framework.control.uav_controller import (
    NeighbourPlan,
    PriorityClaim,
    UAVController,
    UAVRecord,
    agree_priorities,
    check_array,
)
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.problem import MPCProblem
from swarmpc.framework.core.protocols import MotionModel, Obstacle, Solver
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.mission.faults import (
    Channel,
    FaultSettings,
    MarginRule,
    closing_pair,
    held_margin,
)
from swarmpc.framework.mission.workspace import Workspace

__all__ = [
    "NeighbourPlan",
    "PriorityClaim",
    "SwarmController",
    "UAVController",
    "UAVRecord",
    "agree_priorities",
]

log = logging.getLogger(__name__)


class SwarmController:
    """Distributed-in-spirit, sequential-in-priority controller of a whole swarm.

    Parameters
    ----------
    model
        Motion model shared by the UAVs.
    obstacles
        Static obstacles.
    settings
        MPC settings.
    solver
        Solver plugin instance (shared by the UAVs).
    dt
        Sample period (s).
    seed
        Seed of every random draw (per UAV and step: ``default_rng([seed, k, i])``).
    problem_hook
        Called with ``(problem, meta)`` for every subproblem before it is solved, ``meta`` =
        ``{"k", "uav", "part", "warm_start"}`` (``part`` is ``"xy"``, ``"z"`` or ``"xyz"``):
        records the MPC instances for the same-instance validation and the benchmarks. With
        ``workers > 1`` it is called from worker threads.
    workers
        Threads solving the UAVs of one wave concurrently (1: one after the other). The
        compiled solver loops release the GIL; IPOPT solves are serialised by its lock.
    faults
        Communication faults (:mod:`swarmpc.framework.mission.faults`): with any fault on, plans go
        through a :class:`~swarmpc.framework.mission.faults.Channel` (losses, delays, noisy
        positions) and the UAVs are solved one after the other in priority order, each with
        the newest plans it has received from the higher-priority UAVs (and, with
        ``mpc.lower_priority_rows``, from the lower-priority ones: hard rows only), kept
        2 R^p plus the margin of :class:`~swarmpc.framework.mission.faults.MarginRule` away (plan
        age, noise). With
        position noise the controllers plan with the tightened model and protection radius
        of :meth:`~swarmpc.framework.mission.faults.FaultSettings.controller_view` (:attr:`model`,
        :attr:`settings`; the scenario's model stays in :attr:`true_model`).
    workspace
        Ground, ceiling and horizontal bounds (hard rows for every UAV); None: unbounded.
    """

    def __init__(
        self,
        *,
        model: MotionModel,
        obstacles: Sequence[Obstacle],
        settings: MPCSettings,
        solver: Solver,
        dt: float,
        seed: int = 0,
        problem_hook: Callable[[MPCProblem, dict[str, Any]], None] | None = None,
        workers: int = 1,
        faults: FaultSettings | None = None,
        workspace: Workspace | None = None,
    ) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ConfigurationError(f"must be an integer >= 1, got {workers!r}", "workers")
        self.workers = workers
        self._pool: ThreadPoolExecutor | None = None
        self.faults = faults if faults is not None and faults.active else None
        self.channel: Channel | None = None
        #: the ranks applied at the previous faulty step (faults.priority_hold_m)
        self._fault_ranks: dict[int, int] | None = None
        self.model = model
        self.problem_hook = problem_hook
        self.obstacles = tuple(obstacles)
        self.settings = settings
        self.solver = solver
        self.dt = float(dt)
        self.seed = int(seed)
        self.workspace = workspace
        #: the scenario's model (the true dynamics; the stale-plan margins are derived from it)
        self.true_model = model
        if self.faults is not None:  # with noise: tightened model and R^p (faults.py)
            self.model, self.settings = self.faults.controller_view(model, settings, self.dt)
        #: ``mpc.coordination = "synchronous"``: the one-step stale-plan margin rule
        self.sync_margins: MarginRule | None = None
        if settings.coordination == "synchronous":
            if self.faults is not None:
                raise ConfigurationError(
                    'is "synchronous", which is not combined with [faults] (the faulty '
                    "channel delays the plans itself; use sequential)",
                    "mpc.coordination",
                )
            if model.velocity_change_bounds() is None:
                name = getattr(model, "name", type(model).__name__)
                raise ConfigurationError(
                    f'is "synchronous", which needs the one-step stale-plan bound of the model '
                    f"(velocity_change_bounds); model {name!r} has none: use sequential",
                    "mpc.coordination",
                )
            self.sync_margins = FaultSettings().margin_rule(model, self.dt)
        self._uavs: dict[int, UAVController] = {}
        #: the plans of the last step (sample k), for the lower-priority separation rows
        self._last_plans: dict[int, NeighbourPlan] = {}

    def reset(self) -> None:
        """Forget the previous plans (start of a new run)."""
        for ctrl in self._uavs.values():
            ctrl.reset()
        self.channel = None
        self._fault_ranks = None
        self._last_plans = {}

    def close(self) -> None:
        """Shut the worker threads down (they are started again when needed)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def uav(self, i: int) -> UAVController:
        """The single-UAV controller of UAV ``i`` (created on first use)."""
        ctrl = self._uavs.get(i)
        if ctrl is None:
            ctrl = UAVController(
                uav_id=i,
                model=self.model,
                obstacles=self.obstacles,
                settings=self.settings,
                solver=self.solver,
                dt=self.dt,
                seed=self.seed,
                workspace=self.workspace,
            )
            self._uavs[i] = ctrl
        ctrl.problem_hook = self.problem_hook
        return ctrl

    # ---------------------------------------------------------------------------------
    def step(
        self, k: int, states: np.ndarray, reference: np.ndarray, leader_state: np.ndarray
    ) -> list[UAVRecord]:
        """Controls of every UAV at sample ``k``.

        Parameters
        ----------
        k
            Sample index (>= 0; seeds the random draws).
        states
            Current states, shape (n_uav, n_x).
        reference
            Desired x, y, z, psi of every UAV over the longest horizon, shape
            (n_uav, max(N_p) + 1, 4) (m, m, m, rad); more samples are ignored.
        leader_state
            Virtual leader state ``[x, y, v, psi, z, lambda]``, shape (6,) (priority rule 2;
            the leader's layout whatever the UAVs' model).

        Returns
        -------
        list of UAVRecord
            One per UAV, in UAV order.

        Raises
        ------
        ConfigurationError
            (a ValueError) on a wrong shape or a NaN / inf in an argument, e.g.
            "states: must have shape (n_uav, 6), got (6, 5)" or "states[2]: contains NaN".
        """
        states, reference, leader_state = self._check(states, reference, leader_state)
        n = states.shape[0]
        ctrls = [self.uav(i) for i in range(n)]
        if self.faults is not None:
            return self._step_with_faults(k, states, reference, leader_state, ctrls)
        claims = [
            c.priority_claim(states[i], reference[i], leader_state, k) for i, c in enumerate(ctrls)
        ]
        ranks = agree_priorities(claims)
        deps, below = self._dependencies(states, ranks, ctrls[0] if ctrls else None)
        if self.sync_margins is not None and self._last_plans:
            return self._step_synchronous(k, states, reference, ranks, deps, below, ctrls)
        # the previous step's plans of the lower-priority neighbours: hard separation rows
        # only (mpc.lower_priority_rows, docs/safety.md), so that a lower-priority UAV can
        # keep its shifted plan whatever the higher-priority one decides now
        last = self._last_plans if self.settings.lower_priority_rows else {}
        wave: dict[int, int] = {}
        for i in ranks:  # priority order: dependencies first
            wave[i] = 1 + max((wave[j] for j in deps[i]), default=-1)
        records: list[UAVRecord | None] = [None] * n
        plans: dict[int, NeighbourPlan] = {}
        # restamped with this step's ranks once per plan, not once per receiver
        restamped = {j: dataclasses.replace(p, priority=ranks[j]) for j, p in last.items()}

        def solve(i: int) -> UAVRecord:
            nbs = [plans[j] for j in deps[i]]
            nbs += [restamped[j] for j in below[i] if j in restamped]
            return ctrls[i].step(k, states[i], reference[i], nbs, priority=ranks[i])

        for w in range(max(wave.values(), default=-1) + 1):
            members = [i for i in ranks if wave[i] == w]
            recs = self._solve_all(solve, members)
            for i, rec in zip(members, recs, strict=True):
                records[i] = rec
                plans[i] = ctrls[i].neighbour_plan(rec)
        self._last_plans = {i: dataclasses.replace(p, k=k) for i, p in plans.items()}
        return records  # type: ignore[return-value]

    def _solve_all(self, solve: Callable[[int], UAVRecord], members: list[int]) -> list[UAVRecord]:
        """``solve`` for every UAV of ``members`` (independent of each other), in order, on
        ``workers`` threads when there are more than one (identical results)."""
        if self.workers > 1 and len(members) > 1:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=self.workers)
            return list(self._pool.map(solve, members))
        return [solve(i) for i in members]

    def _step_synchronous(
        self,
        k: int,
        states: np.ndarray,
        reference: np.ndarray,
        ranks: dict[int, int],
        deps: dict[int, list[int]],
        below: dict[int, list[int]],
        ctrls: list[UAVController],
    ) -> list[UAVRecord]:
        """One step of ``mpc.coordination = "synchronous"`` (:class:`MPCSettings`): every UAV
        against the plans of sample k - 1, all UAVs independent (one wave)."""
        rule = self.sync_margins
        last = self._last_plans
        lower = self.settings.lower_priority_rows
        # each plan's one-step margin, once per step (it does not depend on the receiver)
        margins = {j: rule.margin(p.positions, k - int(p.k)) for j, p in last.items()}  # type: ignore[union-attr, arg-type]
        # each plan as a higher-priority receiver gets it (with its margin) and as a
        # lower-priority one does (hard rows only, 2 R^p), built once per step
        above = {
            j: dataclasses.replace(p, priority=ranks[j], margin=margins[j]) for j, p in last.items()
        }
        plain = {j: dataclasses.replace(p, priority=ranks[j], margin=0.0) for j, p in last.items()}

        def received(j: int, rank: int) -> NeighbourPlan:
            return above[j] if ranks[j] < rank else plain[j]

        def solve(i: int) -> UAVRecord:
            near = [j for j in deps[i] + (below[i] if lower else []) if j in last]
            nbs = [received(j, ranks[i]) for j in near]
            return ctrls[i].step(k, states[i], reference[i], nbs, priority=ranks[i])

        members = list(ranks)
        recs = self._solve_all(solve, members)
        records: list[UAVRecord | None] = [None] * len(states)
        plans: dict[int, NeighbourPlan] = {}
        for i, rec in zip(members, recs, strict=True):
            records[i] = rec
            plans[i] = dataclasses.replace(ctrls[i].neighbour_plan(rec), k=k)
        self._last_plans = plans
        return records  # type: ignore[return-value]

    def _step_with_faults(
        self,
        k: int,
        states: np.ndarray,
        reference: np.ndarray,
        leader_state: np.ndarray,
        ctrls: list[UAVController],
    ) -> list[UAVRecord]:
        """One step over a faulty channel (see the class docstring)."""
        n = len(states)
        if self.channel is None or self.channel.n_uav != n:
            rule = self.faults.margin_rule(self.true_model, self.dt)  # type: ignore[union-attr]
            self.channel = Channel(self.faults, n, margins=rule)  # type: ignore[arg-type]
        ch = self.channel
        launch = self.faults.launch_exchange and self._fault_ranks is None  # type: ignore[union-attr]
        seen = ch.measure(k, states, self.model.position_indices)
        claims = [
            c.priority_claim(seen[i], reference[i], leader_state, k) for i, c in enumerate(ctrls)
        ]
        ranks = agree_priorities(claims)
        ix, iy, iz = self.model.position_indices
        if self._fault_ranks is not None:  # faults.priority_hold_m (0: nothing held)
            hold = float(self.faults.priority_hold_m)  # type: ignore[union-attr]
            ranks = hold_order(ranks, self._fault_ranks, seen[:, [ix, iy, iz]], hold)
        self._fault_ranks = ranks
        records: list[UAVRecord | None] = [None] * n
        held = self.faults.margin_growth == "held"  # type: ignore[union-attr]
        # every UAV's position at k + 1: fixed by its (measured) state at k (eq. 3)
        own_next = np.array(
            [self.model.step_batch(x, self.model.hold_control(x), self.dt) for x in seen]
        )[:, [ix, iy, iz]]
        base = 2.0 * self.settings.protection_radius
        lower = self.settings.lower_priority_rows  # their newest plans: hard rows only
        mutual = lower and self.faults.mutual_margin == "closing"  # type: ignore[union-attr]
        if mutual:  # the constant-velocity continuations of faults.closing_pair
            pos, vel = self.model.kinematics(seen)
            horizon_s = self.settings.safety_steps(self.dt) * self.dt
        for i, rank in ranks.items():
            ch.deliver(k)
            nbs = []
            for j, rj in ranks.items():
                if j == i or (rj > rank and not lower):
                    continue
                got = ch.received(k, i, j, ctrls[i].max_horizon)
                if got is not None:  # kept 2 R^p + margin away (stale plan, noise)
                    # a lower-priority plan: 2 R^p only, as over a perfect link (uav_controller),
                    # unless the pair is closing in (faults.mutual_margin = "closing")
                    margin = got.margin if rj < rank else 0.0
                    if rj > rank and mutual:
                        d = closing_pair(pos[i], vel[i], pos[j], vel[j], horizon_s)
                        margin = got.margin if d < base + got.margin else 0.0
                    if held:
                        margin = held_margin(margin, own_next[i], got.positions[1], base)
                    nbs.append(
                        NeighbourPlan(uav_id=j, positions=got.positions, priority=rj, margin=margin)
                    )
            rec = ctrls[i].step(k, seen[i], reference[i], nbs, priority=rank)
            records[i] = rec
            plan = ctrls[i].neighbour_plan(rec).positions
            if launch:  # the pre-flight exchange of the first plans (faults.launch_exchange)
                ch.broadcast(k, i, plan, launch=True)
            ch.broadcast(k, i, plan)
        return records  # type: ignore[return-value]

    def _dependencies(
        self, states: np.ndarray, ranks: dict[int, int], ctrl: UAVController | None
    ) -> tuple[dict[int, list[int]], dict[int, list[int]]]:
        """Per UAV, the higher-priority UAVs it can interact with (highest first), and the
        lower-priority ones."""
        if ctrl is None:
            return {}, {}
        ix, iy, iz = self.model.position_indices
        pos = states[:, [ix, iy, iz]]
        radius = 2.0 * ctrl.reach + ctrl.interaction_distance
        near = cKDTree(pos).query_ball_point(pos, r=radius * (1.0 + 1e-9) + 1e-9)
        above = {
            i: sorted((j for j in near[i] if ranks[j] < ranks[i]), key=ranks.__getitem__)
            for i in ranks
        }
        below = {i: sorted(j for j in near[i] if ranks[j] > ranks[i]) for i in ranks}
        return above, below

    def _check(
        self, states: Any, reference: Any, leader_state: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nx = self.model.n_x
        states = check_array(states, "states", (None, nx), f"(n_uav, {nx})")
        n = states.shape[0]
        rows = max(self.settings.horizon_long, self.settings.horizon_short) + 1
        reference = check_array(reference, "reference", (n, None, 4), f"({n}, {rows}, 4)")
        if reference.shape[1] < rows:
            raise ConfigurationError(
                f"must have shape ({n}, {rows}, 4) (max(N_p) + 1 samples of x, y, z, psi per "
                f"UAV), got {reference.shape}",
                "reference",
            )
        leader_state = check_array(leader_state, "leader_state", (6,), "(6,)")
        return states, reference, leader_state

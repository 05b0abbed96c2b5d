"""Single-UAV MPC controller (sections 3-4 of the paper), the building block of every stack.

One :class:`UAVController` per UAV: a distributed stack runs one per node, and
:class:`swarmpc.framework.control.controller.SwarmController` is a loop over them in priority order.
Per step: activation of the obstacle terms from the state at k, horizon switch (eq. 23),
the UAV-UAV terms against the plans of the higher-priority neighbours (section 3.3, eqs.
19-20; lower-priority plans give hard separation rows only, docs/safety.md), problem
assembly, semi-decoupled or coupled solve, and the documented fallback chain. No global
state, no printing.

Fallback chain, as implemented (the name is recorded per step in :attr:`UAVRecord.fallback`,
None when the solver's own answer is applied; the status in :attr:`UAVRecord.status`):

0. Warm start: the previous plan shifted by one step with its last control held; on the first
   step, or when the previous plan is not finite, the hold-the-state plan.
1. Each subproblem goes to the solver plugin. A plugin that raises (any ``Exception`` except
   :class:`ConfigurationError`, :class:`PluginError` and :class:`MissingDependencyError`,
   which are a user's or an installation's mistake and propagate, as does
   ``KeyboardInterrupt``), or returns controls ``U`` with a NaN or inf, or anything but a
   :class:`SolveResult` whose ``U`` has shape (N_m, n_u), is logged (warning) and its answer
   replaced by the warm start: status ``"error:<ExceptionName>"``, ``"non_finite_controls"``
   or ``"invalid_result"``, fallback ``"shifted_plan"`` (the warm start, whichever of step
   0's plans it is). The other subproblem then starts from that plan. Inside a
   solver, its own fallbacks apply (PIO family and PSO: the first feasible candidate of the
   initialisation, section 4.2 step 6, ``"first_feasible"``; IPOPT: a cold restart, then its
   last iterate ``"last_iterate"`` or its warm start ``"warm_start"``).
2. The resulting full plan when it is finite and feasible (fallback: the solver fallback that
   produced it, if any).
3. Else the warm start (shifted plan) when it is feasible: ``"shifted_plan"``.
4. Else the safest plan by :meth:`MPCProblem.hazard_key` (``mpc.hazard_order``; by default
   the later first violation of the obstacle, workspace and separation rows together, then
   obstacle and workspace rows first, then separation, then model rows; per group the later
   first violation, then the smaller violation) among the solver's finite answer
   (``"least_violation"``), the shifted plan (``"shifted_plan"``), the hold-the-state plan
   (``"hold"``) and the braking / level-off plan (``"brake"``: slowest admissible speed,
   current yaw, the altitude command that brings the vertical speed closest to zero); ties
   go to the earlier one.
5. The applied control is the first row of the plan clipped into the admissible box of eq. 5
   at x(k) (rate limits and the next state's bounds), so it is always finite and within
   Table 5. A NaN never reaches the control, the plan or the broadcast trajectory.

Status: ``"ok"``; ``"recovered:<status>"`` when a subproblem failed (the first failing status)
but the final plan is feasible; else the first failing status, or ``"infeasible"``.

Priority agreement: every node publishes a :class:`PriorityClaim` computed from its own state
(:meth:`UAVController.priority_claim`); :func:`agree_priorities` turns the set of claims into
the same ranks on every node (rules 1 > 2 > 3 of section 3.3, ties by ``uav_id``).
"""

from __future__ import annotations

import itertools
import logging
import math
import numbers
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.control.exchange import (
    NeighbourPlan,
    PriorityClaim,
    UAVRecord,
    agree_priorities,
)
from swarmpc.framework.control.priority import horizon_for, threat_level
from swarmpc.framework.core.errors import (
    ConfigurationError,
    MissingDependencyError,
    PluginError,
    SolverError,
)
from swarmpc.framework.core.geometry import NORM_BIAS_M
from swarmpc.framework.core.problem import Evaluation, MPCProblem, control_parts, cost_weights
from swarmpc.framework.core.protocols import Activation, MotionModel, Obstacle, Solver, SolveResult
from swarmpc.framework.core.registry import solvers
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.mission.leader import LEADER_POSITION
from swarmpc.framework.mission.workspace import UNBOUNDED, Workspace
from swarmpc.obstacles.groups import ObstacleGroups

__all__ = [
    "NeighbourPlan",
    "PriorityClaim",
    "ProblemHook",
    "UAVController",
    "UAVRecord",
    "admissible_rollout",
    "agree_priorities",
    "check_array",
    "max_step_displacement",
    "reference_rows",
]

log = logging.getLogger(__name__)

#: how far (in the control's units) the clip into eq. 5's box may move the first control of
#: a certified plan before the controller warns that the UAV leaves the certified path (a
#: solver's rows hold to ~1e-8; more means the model's rows do not hold its box,
#: :func:`swarmpc.framework.plugins.contracts.check_model`)
CLIP_WARN = 1e-6

#: signature of the hook that records every subproblem: ``hook(problem, meta)``
ProblemHook = Callable[[MPCProblem, dict[str, Any]], None]


# --- input validation ----------------------------------------------------------------------


def check_array(value: Any, name: str, shape: Sequence[int | None], expected: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape``, else a ValueError naming ``name``.

    Parameters
    ----------
    value
        Array-like input.
    name
        Argument name used in the message (``"states"``).
    shape
        Required shape; ``None`` entries accept any length.
    expected
        The shape as the user should read it (``"(n_uav, 6)"``).

    Raises
    ------
    ConfigurationError
        (a ValueError) "states: must have shape (n_uav, 6), got (6, 5)", "states[2]: contains
        NaN", or "state: contains inf (component 4)".
    """
    arr = _as_array(value, name, shape, expected)
    _check_finite(arr, name)
    return arr


def _as_array(value: Any, name: str, shape: Sequence[int | None], expected: str) -> np.ndarray:
    """:func:`check_array` without the finiteness check."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(
            f"must be a float array of shape {expected}, got {type(value).__name__}", name
        ) from None
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        raise ConfigurationError(f"must have shape {expected}, got {tuple(arr.shape)}", name)
    return arr


def _check_finite(arr: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(arr)
    if not bad.any():
        return
    first = tuple(int(i) for i in np.argwhere(bad)[0])
    what = "NaN" if np.isnan(arr[first]) else "inf"
    if arr.ndim == 1:
        raise ConfigurationError(f"contains {what} (component {first[0]})", name)
    raise ConfigurationError(f"contains {what}", f"{name}[{first[0]}]")


def _check_index(value: Any, name: str, minimum: int) -> int:
    if type(value) is int and value >= minimum:  # the common case, without the ABC checks
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ConfigurationError(f"must be an integer >= {minimum}, got {value!r}", name)
    return int(value)


# --- the controller ------------------------------------------------------------------------


def admissible_rollout(model: MotionModel, x0: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
    """A control sequence clipped step by step into the admissible box of eq. 5.

    Parameters
    ----------
    model
        The motion model (:meth:`MotionModel.admissible_box`, :meth:`MotionModel.step_batch`).
    x0
        State at the first control, shape (n_x,).
    U
        Control sequence, shape (N_m, n_u), in the model's units.
    dt
        Sample period tau (s).

    Returns
    -------
    np.ndarray
        (N_m, n_u): row s clipped into the box at the state its predecessors lead to from
        ``x0`` (eq. 3), so the sequence meets eq. 5's rows of every step; a bound that is not
        finite (or an empty box) leaves that control as it is. An admissible ``U`` comes back
        unchanged.
    """
    out = np.array(U, dtype=float)
    x = np.asarray(x0, dtype=float)
    for s in range(len(out)):
        lo, hi = model.admissible_box(x, dt)
        lo, hi = np.asarray(lo, dtype=float).reshape(-1), np.asarray(hi, dtype=float).reshape(-1)
        ok = np.isfinite(lo) & np.isfinite(hi) & (lo <= hi)
        out[s] = np.where(ok, np.clip(out[s], lo, hi), out[s])
        x = model.step_batch(x, out[s], dt)
    return out


class UAVController:
    """MPC controller of one UAV (sections 3-4), for distributed stacks.

    Parameters
    ----------
    uav_id
        Index of this UAV (seeds the draws, names the subproblems, is its broadcast id).
    model
        Motion model of the UAV.
    obstacles
        Static obstacles.
    settings
        MPC settings.
    solver
        Solver plugin instance (may be shared between controllers).
    dt
        Sample period (s).
    seed
        Seed of every random draw (at step k: ``default_rng([seed, k, uav_id])``).
    problem_hook
        Called with ``(problem, meta)`` for every subproblem before it is solved, ``meta`` =
        ``{"k", "uav", "part", "warm_start"}`` (``part`` is ``"xy"``, ``"z"`` or ``"xyz"``).
    workspace
        Ground, ceiling and horizontal bounds
        (:class:`swarmpc.framework.mission.workspace.Workspace`); None: unbounded (the paper).

    Examples
    --------
    One step of a node (``claims`` and ``plans`` received from the other nodes)::

        ranks = agree_priorities([ctrl.priority_claim(x, ref, leader), *claims])
        rec = ctrl.step(k, x, ref, plans, priority=ranks[ctrl.uav_id])
        publish(ctrl.neighbour_plan(rec, k))
    """

    def __init__(
        self,
        *,
        uav_id: int,
        model: MotionModel,
        obstacles: Sequence[Obstacle],
        settings: MPCSettings,
        solver: Solver,
        dt: float,
        seed: int = 0,
        problem_hook: ProblemHook | None = None,
        workspace: Workspace | None = None,
    ) -> None:
        self.uav_id = _check_index(uav_id, "uav_id", 0)
        self.workspace = workspace if workspace is not None else UNBOUNDED
        self.model = model
        self.problem_hook = problem_hook
        self.obstacles = tuple(obstacles)
        self.settings = settings
        self.solver = solver
        self.dt = float(dt)
        self.seed = int(seed)
        self.kind_table = tuple(sorted({type(o) for o in self.obstacles}, key=lambda c: c.kind))
        # boxes and walls closer than 2 R^p form one structure for the avoidance decision
        # (an opening is a way through; docs/safety.md); every other obstacle keeps the
        # paper's per-obstacle rules. (The built-in structure kinds live with the obstacle
        # plugins; the import of swarmpc.obstacles.groups is the one place the controller
        # names them.)
        self._groups = ObstacleGroups(self.obstacles, settings.protection_radius)
        self._repair: Solver | None = None
        if settings.safety_repair_solver != "own":  # an unknown name fails here, not mid-run
            solvers.get(settings.safety_repair_solver)
        self._prev_plan: np.ndarray | None = None
        #: the last plan that held every hard row, and the sample it was made at
        self._certified: tuple[int, np.ndarray] | None = None
        self._decision: tuple[bytes, list[Activation], int] | None = None
        self._obs_params = (
            np.array([o.parameter_row() for o in self.obstacles])
            if self.obstacles
            else np.zeros((0, Obstacle.PARAM_WIDTH))
        )
        self._obs_kinds = [self.kind_table.index(type(o)) for o in self.obstacles]
        #: per obstacle: its velocity (m/s) (3,), the distance it moves per sample (m) and
        #: whether it is convex (constants of a run, read at every step by the cull)
        self._obs_motion = [
            (v, float(np.linalg.norm(v)) * self.dt, 1.0 if getattr(o, "convex", False) else 0.0)
            for o in self.obstacles
            for v in (o.velocity,)
        ]
        s = settings
        self.weights = cost_weights(s, type(model))
        self.term_params = np.array(
            [s.r_obs_xy, s.protection_radius, s.barrier_epsilon, s.r_uav_xy, s.r_uav_z]
        )
        #: longest N_p (the reference must cover max(N_p) + 1 samples)
        self.max_horizon = max(s.horizon_long, s.horizon_short)
        #: N_s (steps) at this tau: mpc.safety_horizon, or mpc.safety_time_s (docs/safety.md)
        self.safety_steps = s.safety_steps(self.dt)
        #: steps over which the hard rows are evaluated: max(N_p, N_s) (docs/safety.md)
        self.constraint_horizon = max(self.max_horizon, self.safety_steps)
        #: largest distance (m) a UAV moves in one sample (Table 5 speed bounds, eq. 3)
        self.step_reach = max_step_displacement(model, self.dt)
        #: distance (m) a UAV can cover within the constraint horizon
        self.reach = self.step_reach * self.constraint_horizon
        #: separation below which a neighbour matters: 2 R^p (hard row) or the term's reach
        self.interaction_distance = max(2.0 * s.protection_radius, s.uav_activation)
        #: ``"semi"`` or ``"coupled"`` (``"auto"`` resolved with the solver's preference)
        self.decoupling = (
            s.decoupling
            if s.decoupling != "auto"
            else getattr(solver, "preferred_decoupling", "semi")
        )

    def reset(self) -> None:
        """Forget the previous plan (start of a new run)."""
        self._prev_plan = None
        self._certified = None
        self._decision = None

    # --- shared information ------------------------------------------------------------
    def priority_claim(
        self,
        state: np.ndarray,
        reference: np.ndarray,
        leader_state: np.ndarray,
        k: int = 0,
    ) -> PriorityClaim:
        """This UAV's claim for the priority agreement (section 3.3) at the current sample.

        Parameters
        ----------
        state
            Current state, shape (n_x,).
        reference
            Desired x, y, z, psi over the horizon, shape (max(N_p) + 1, 4) (m, m, m, rad);
            row 0 is the anticipated position of rule 3.
        leader_state
            Virtual leader state ``[x, y, v, psi, z, lambda]``, shape (6,) (rule 2; the
            leader's layout whatever the UAV's model).
        k
            Sample index (where moving obstacles are at t = k dt; 0 for static ones).
        """
        k = _check_index(k, "k", 0)
        x0 = self._check_state(state, "state")
        ref = self._check_reference(reference, "reference")
        lead = check_array(leader_state, "leader_state", (6,), "(6,)")
        acts, _ = self._decide(x0, k, ref)
        p0, pl = self._position(x0), lead[list(LEADER_POSITION)]
        return PriorityClaim(
            uav_id=self.uav_id,
            threat=threat_level(acts, self.obstacles),
            dist_leader=float(np.linalg.norm(p0 - pl, axis=-1)),
            dist_slot=float(np.linalg.norm(p0 - ref[0, :3], axis=-1)),
        )

    def neighbour_plan(self, record: UAVRecord, k: int | None = None) -> NeighbourPlan:
        """The message to broadcast after a step: ``record``'s predicted positions.

        Parameters
        ----------
        record
            The record :meth:`step` returned.
        k
            Sample index of that step (lets late receivers advance the plan), or None.
        """
        return NeighbourPlan(
            uav_id=self.uav_id,
            positions=self._position(record.trajectory),
            priority=record.priority,
            k=k,
        )

    # --- one step ----------------------------------------------------------------------
    def step(
        self,
        k: int,
        state: np.ndarray,
        reference: np.ndarray,
        neighbours: Sequence[NeighbourPlan] = (),
        *,
        priority: int = 1,
    ) -> UAVRecord:
        """Control of this UAV at sample ``k``.

        Parameters
        ----------
        k
            Sample index (>= 0; seeds the random draws).
        state
            Current state, shape (n_x,).
        reference
            Desired x, y, z, psi over the horizon, shape (max(N_p) + 1, 4) (m, m, m, rad);
            more rows (up to :func:`reference_rows`) let walls and groups of touching
            obstacles see whether the formation slot passes an opening ahead.
        neighbours
            Plans received from the other UAVs. Those of higher priority (smaller rank than
            ``priority``) are avoided (eqs. 19-20, hard separation); the others (section 3.3:
            ignored) give hard separation rows only when ``mpc.lower_priority_rows`` is on
            (pass their plans of the previous sample, ``k`` set, as SwarmController does).
        priority
            This UAV's rank (1 = highest), e.g. from :func:`agree_priorities`.

        Returns
        -------
        UAVRecord
            Control, plan, predicted trajectory (to broadcast) and the step record.

        Raises
        ------
        ConfigurationError
            (a ValueError) on a wrong shape or a NaN / inf in ``state``, ``reference`` or a
            neighbour plan, a negative ``k``, or a neighbour with this UAV's id or rank.
        """
        k = _check_index(k, "k", 0)
        priority = _check_index(priority, "priority", 1)
        x0 = self._check_state(state, "state")
        ref = self._check_reference(reference, "reference")
        plans = self._higher_priority_plans(k, neighbours, priority)
        acts, horizon = self._decide(x0, k, ref)
        rec = self._solve(k, x0, ref, horizon, priority, acts, plans)
        self._prev_plan = rec.plan
        return rec

    # --- validation --------------------------------------------------------------------
    def _check_state(self, value: Any, name: str) -> np.ndarray:
        nx = self.model.n_x
        return check_array(value, name, (nx,), f"({nx},)")

    def _check_reference(self, value: Any, name: str) -> np.ndarray:
        rows = self.max_horizon + 1
        ref = check_array(value, name, (None, 4), f"({rows}, 4)")
        if ref.shape[0] < rows:
            raise ConfigurationError(
                f"must have shape ({rows}, 4) (max(N_p) + 1 samples of x, y, z, psi), "
                f"got {ref.shape}",
                name,
            )
        return ref

    def _higher_priority_plans(
        self, k: int, neighbours: Sequence[NeighbourPlan], priority: int
    ) -> list[tuple[np.ndarray, float, bool]]:
        """Validated positions (m, 3), extra separation (m) and "rows only" of the plans to
        avoid: the higher-priority ones, highest first (terms and rows, eqs. 19-20), then,
        with ``mpc.lower_priority_rows``, the lower-priority ones (hard rows only)."""
        kept: list[tuple[int, int, np.ndarray, float]] = []
        given: list[np.ndarray] = []  # every plan's positions, checked finite at once below
        seen: set[int] = set()
        ranks: dict[int, int] = {}  # rank -> index in neighbours
        for j, nb in enumerate(neighbours):
            name = f"neighbours[{j}]"
            if not isinstance(nb, NeighbourPlan):
                raise ConfigurationError(f"must be a NeighbourPlan, got {type(nb).__name__}", name)
            uid = _check_index(nb.uav_id, f"{name}.uav_id", 0)
            rank = _check_index(nb.priority, f"{name}.priority", 1)
            if uid == self.uav_id or uid in seen:
                what = "this UAV's own id" if uid == self.uav_id else "an id given twice"
                raise ConfigurationError(f"is {uid}, {what}", f"{name}.uav_id")
            seen.add(uid)
            if rank == priority:
                raise ConfigurationError(
                    f"is {rank}, the same rank as this UAV's (ranks must come from one agreement)",
                    f"{name}.priority",
                )
            if rank in ranks:
                raise ConfigurationError(
                    f"is {rank}, the rank of neighbours[{ranks[rank]}] too (ranks must come "
                    "from one agreement)",
                    f"{name}.priority",
                )
            ranks[rank] = j
            q = _as_array(nb.positions, f"{name}.positions", (None, 3), "(m, 3)")
            given.append(q)
            if len(q) == 0:
                raise ConfigurationError(
                    "must have shape (m, 3) with m >= 1, got (0, 3)", f"{name}.positions"
                )
            if nb.k is not None:
                lag = k - _check_index(nb.k, f"{name}.k", 0)
                if not 0 <= lag < len(q):
                    raise ConfigurationError(
                        f"is {nb.k}: a plan of {len(q)} positions from sample {nb.k} does not "
                        f"cover the current sample k={k}",
                        f"{name}.k",
                    )
                q = q[lag:]
            margin = nb.margin
            if not (type(margin) is float and 0.0 <= margin < math.inf) and (
                isinstance(margin, bool)
                or not isinstance(margin, numbers.Real)
                or not (np.isfinite(margin) and margin >= 0)
            ):
                raise ConfigurationError(
                    f"must be a finite number >= 0 (m), got {margin!r}", f"{name}.margin"
                )
            if rank < priority or self.settings.lower_priority_rows:
                kept.append((rank, uid, q, float(margin)))
        if given and not np.isfinite(np.concatenate(given)).all():
            for j, q in enumerate(given):  # the first plan with a NaN or inf names itself
                _check_finite(q, f"neighbours[{j}].positions")
        kept.sort(key=lambda t: (t[0], t[1]))
        return [(q, m, rank > priority) for rank, _, q, m in kept]

    # --- internals ---------------------------------------------------------------------
    def _position(self, x: np.ndarray) -> np.ndarray:
        ix, iy, iz = self.model.position_indices
        return x[..., [ix, iy, iz]]

    def _decide(
        self, x0: np.ndarray, k: int, ref: np.ndarray | None = None
    ) -> tuple[list[Activation], int]:
        """Activations and N_p (eq. 23) from the state at k (memoised for the last state and
        reference), against the obstacles where they are at t = k dt; ``ref`` (rows x, y, z,
        psi from sample k on) feeds the reference rule of walls and groups
        (:mod:`swarmpc.obstacles.groups`, step 4)."""
        key = x0.tobytes() + int(k).to_bytes(8, "little")
        if ref is not None:
            key += np.ascontiguousarray(ref).tobytes()
        if self._decision is None or self._decision[0] != key:
            s = self.settings
            t = k * self.dt
            positions = None if ref is None else ref[:, :3]
            kin = self.model.kinematic_state(x0)  # the obstacles' layout, any model
            acts = self._groups.activations_at(kin, t, s, positions)
            horizon = horizon_for(acts, s.detection_rule, s.horizon_long, s.horizon_short)
            self._decision = (key, acts, horizon)
        return self._decision[1], self._decision[2]

    def _warm_start(self, x0: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one step (last control held), clipped into eq. 5's
        admissible box along its rollout from ``x0`` (``mpc.warm_start_projection``); the
        hold-the-state plan when there is none or it is not a finite (N_m, n_u) array."""
        nm = self.settings.control_horizon
        prev = self._prev_plan
        if prev is None or prev.shape != (nm, self.model.n_u) or not np.all(np.isfinite(prev)):
            return np.tile(self.model.hold_control(x0), (nm, 1))
        shifted = np.vstack([prev[1:], prev[-1:]])  # shifted by one step, last control held
        if not self.settings.warm_start_projection:
            return shifted
        return admissible_rollout(self.model, x0, shifted, self.dt)

    def _solve(
        self,
        k: int,
        x0: np.ndarray,
        ref_full: np.ndarray,
        horizon: int,
        rank: int,
        acts: list[Activation],
        plans: list[tuple[np.ndarray, float, bool]],
    ) -> UAVRecord:
        i = self.uav_id
        p0 = self._position(x0)
        ref = ref_full[: horizon + 1]
        warm = self._warm_start(x0)
        base = self._assemble(x0, p0, ref, horizon, acts, plans, warm, k * self.dt)
        rng = np.random.default_rng([self.seed, k, i])
        t0 = time.perf_counter()
        results: list[SolveResult] = []
        if self.decoupling == "semi":
            # the two subproblems of section 4.2 (semi-decoupled model) in the order of
            # mpc.semi_order: by default z first with the xy commands of the shifted previous
            # plan, then xy with the new altitude commands ("xy_z": the paper's order)
            plan = warm
            for part, free in self._semi_sequence(acts):
                p = self._problem(base, free=free, ufix=plan, tag=(i, part))
                self._record(p, k, plan)
                r = self._call_solver(p, plan, rng, k)
                results.append(r)
                plan = r.U
        else:
            pc = self._problem(base, free=tuple(range(self.model.n_u)), ufix=warm, tag=(i, "xyz"))
            self._record(pc, k, warm)
            rc = self._call_solver(pc, warm, rng, k)
            results.append(rc)
            plan = rc.U
        solve_time = time.perf_counter() - t0
        full = self._problem(base, free=tuple(range(self.model.n_u)), ufix=plan, tag=(i, "eval"))
        plan, ev, fallback = self._fallback(full, plan, warm, x0, results)
        safety = None
        if not ev.feasible and self.settings.safety_layer == "manoeuvres":

            def repair(U: np.ndarray) -> SolveResult:
                pr = self._problem(base, free=tuple(range(self.model.n_u)), ufix=U, tag=(i, "xyz"))
                return self._call_solver(pr, U, rng, k, self._repair_solver())

            plan, ev, safety = self._safety_layer(full, plan, ev, k, repair)
            if safety == "uncertified":
                log.warning(
                    "k=%d uav=%d: no plan holds every hard row over the safety horizon "
                    "(least violation %.3g applied)",
                    k,
                    i,
                    ev.violation,
                )
        if ev.feasible:
            self._certified = (k, plan)
        failed = [str(r.status) for r in results if not r.success]
        if ev.feasible:
            status = "ok" if not failed else f"recovered:{failed[0]}"
        else:
            status = failed[0] if failed else "infeasible"
        if fallback is not None:
            log.debug("k=%d uav=%d: fallback %s (status %s)", k, i, fallback, status)
        # the applied control always lies in the admissible box of eq. 5 (rate limits and
        # the next state's bounds): an infeasible plan never breaks Table 5 when applied
        lo, hi = self.model.admissible_box(x0, self.dt)
        control = np.clip(plan[0], lo, hi)
        if not np.all(np.isfinite(control)):  # only a non-finite box could do this
            raise SolverError(
                f"k={k} uav={i}: no finite control inside the admissible box of eq. 5 "
                f"(box [{lo}, {hi}], plan row {plan[0]})"
            )
        moved = float(np.max(np.abs(control - plan[0])))
        if ev.feasible and moved > CLIP_WARN:
            log.warning(
                "k=%d uav=%d: the certified plan's first control lies %.3g outside eq. 5's "
                "admissible box and is applied clipped, off the certified path (the model's "
                "constraint rows do not hold its control box)",
                k,
                i,
                moved,
            )
        active = [(o.name, a.mode) for o, a in zip(self.obstacles, acts, strict=True) if a.detected]
        return UAVRecord(
            control=control,
            plan=plan,
            trajectory=ev.trajectory,
            horizon=horizon,
            priority=rank,
            active=active,
            cost=ev.cost,
            violation=ev.violation,
            feasible=ev.feasible,
            status=status,
            fallback=fallback,
            solve_time=solve_time,
            results=results,
            safety=safety,
        )

    def _semi_sequence(self, acts: Sequence[Activation]) -> list[tuple[str, tuple[int, ...]]]:
        """The subproblems of a semi-decoupled solve in order (``mpc.semi_order``): each a
        part name and the free controls (the model's controls of the xy or z cost,
        :func:`~swarmpc.framework.core.problem.control_parts`)."""
        parts = control_parts(type(self.model))
        xy = ("xy", tuple(c for c, p in enumerate(parts) if p == 0))
        z = ("z", tuple(c for c, p in enumerate(parts) if p == 1))
        order = self.settings.semi_order
        leap = any(a.z_term is not None for a in acts)
        if order == "z_xy" or (order == "leap_z_first" and leap):
            return [z, xy]
        if order == "xy_z_xy":
            return [xy, z, xy]
        return [xy, z]

    def _safety_layer(
        self,
        problem: MPCProblem,
        plan: np.ndarray,
        ev: Evaluation,
        k: int,
        repair: Callable[[np.ndarray], SolveResult] | None = None,
    ) -> tuple[np.ndarray, Evaluation, str]:
        """Replace a plan that breaks a hard row by the best certified manoeuvre.

        Candidates (:meth:`manoeuvres`): every combination of "bottom of the admissible
        box", "hold" and "top of the box" per control (for the paper's model: brake / keep /
        speed up, turn one way / keep / the other at the rate limit, descend / keep / climb),
        held over the control horizon, and the last certified plan shifted to the current
        sample. Each is evaluated with the same problem (every hard row over the safety
        horizon); the cheapest one that holds every row is applied. When none does, the
        solver is run once more on the coupled problem (all controls free), started from the
        least-violating candidate (``repair``; verdict ``"manoeuvre:repair"`` when its answer
        holds every row; the solver is ``mpc.safety_repair_solver``, APCMPIO by default: a
        population search that minimises the violation when nothing is feasible). Otherwise
        the candidate (or ``plan``) that ranks first by :meth:`MPCProblem.hazard_key` is
        applied (``mpc.hazard_order``: by default the first violation of the obstacle,
        workspace and separation rows together furthest ahead, then obstacle and workspace
        rows first, then separation, then the model rows; per group the first violation
        furthest ahead, then the least violation), and the verdict is ``"uncertified"``.
        """
        best: tuple[np.ndarray, Evaluation, str] | None = None

        def worse(a: Evaluation, b: Evaluation) -> bool:
            # the order of the docstring above (mpc.hazard_order)
            return problem.hazard_key(a) > problem.hazard_key(b)

        least = (plan, ev, "uncertified")
        for name, U in self.manoeuvres(problem, k):
            e = problem.evaluate(U)
            if e.feasible:
                if best is None or e.cost < best[1].cost:
                    best = (U, e, f"manoeuvre:{name}")
            elif worse(least[1], e):
                least = (U, e, "uncertified")
        if best is None and repair is not None:
            res = repair(least[0])
            if np.all(np.isfinite(res.U)):
                e = problem.evaluate(res.U)
                if e.feasible:
                    best = (np.array(res.U, dtype=float), e, "manoeuvre:repair")
                elif worse(least[1], e):
                    least = (np.array(res.U, dtype=float), e, "uncertified")
        return best if best is not None else least

    def manoeuvres(self, problem: MPCProblem, k: int) -> list[tuple[str, np.ndarray]]:
        """The manoeuvre library at sample ``k`` for ``problem`` (all controls free).

        Returns
        -------
        list of (name, U)
            ``U`` (N_m, n_u). Names like ``"v_c=min,psi_c=max,z_c=hold"`` (the model's
            control names; min / max: the bottom / top of eq. 5's admissible box at each
            predicted state, hold: :meth:`MotionModel.hold_control`), ``"brake"`` (the
            model's :meth:`~swarmpc.framework.core.protocols.MotionModel.brake_control` at each
            predicted state: for the paper's model slowest speed, current yaw, level off;
            for a point mass, decelerate towards rest) and ``"last_certified"``.
        """
        nm, nu = problem.control_horizon, problem.n_u
        hold = problem.encode(problem.hold_plan()).reshape(nm, nu)
        names = tuple(self.model.control_names)
        out: list[tuple[str, np.ndarray]] = []
        for combo in itertools.product(("min", "hold", "max"), repeat=nu):
            z = hold.copy()
            for c, level in enumerate(combo):
                if level != "hold":
                    z[:, c] = 0.0 if level == "min" else 1.0
            label = ",".join(f"{n}={lv}" for n, lv in zip(names, combo, strict=True))
            out.append((label, problem.decode(z.reshape(-1))))
        out.append(("brake", self._brake_plan(problem, problem.x0)))
        if self._certified is not None:
            k0, U = self._certified
            lag = k - k0
            if 0 < lag:
                shifted = np.vstack([U[min(lag, nm - 1) :], np.repeat(U[-1:], min(lag, nm - 1), 0)])
                out.append(("last_certified", shifted[:nm]))
        return out

    def _record(self, problem: MPCProblem, k: int, warm: np.ndarray) -> None:
        if self.problem_hook is not None:
            meta = {"k": k, "uav": self.uav_id, "part": problem.tag[1], "warm_start": warm.copy()}
            self.problem_hook(problem, meta)

    def _repair_solver(self) -> Solver:
        """The solver of the safety layer's coupled re-solve (``mpc.safety_repair_solver``:
        a registered name, or ``"own"`` for this controller's own solver)."""
        name = self.settings.safety_repair_solver
        if name == "own" or name == getattr(self.solver, "name", None):
            return self.solver
        if self._repair is None:
            self._repair = solvers.get(name)()
        return self._repair

    def _call_solver(
        self,
        problem: MPCProblem,
        warm: np.ndarray,
        rng: np.random.Generator,
        k: int,
        solver: Solver | None = None,
    ) -> SolveResult:
        """The plugin's result for one subproblem (step 1 of the chain, module docstring).

        An exception from the plugin, or a result without finite controls of shape
        (N_m, n_u), is logged and becomes a failed result holding ``warm`` (fallback
        ``"shifted_plan"``). Configuration, plugin and missing-dependency errors propagate.
        """
        part = problem.tag[1]
        solver = solver if solver is not None else self.solver
        try:
            res = solver.solve(problem, warm, rng)
        except (ConfigurationError, PluginError, MissingDependencyError):
            raise
        except Exception as exc:  # a failing plugin must not stop the swarm
            log.warning(
                "k=%d uav=%d %s: solver %s raised %s: %s; using the shifted plan",
                k,
                self.uav_id,
                part,
                getattr(self.solver, "name", type(self.solver).__name__),
                type(exc).__name__,
                " ".join(str(exc).splitlines()),
            )
            return self._failed_result(problem, warm, f"error:{type(exc).__name__}", str(exc))
        shape = (problem.control_horizon, problem.n_u)
        try:
            U = np.asarray(getattr(res, "U", None), dtype=float)
        except (TypeError, ValueError):
            U = None
        if not isinstance(res, SolveResult) or U is None or U.shape != shape:
            status, what = "invalid_result", f"not a SolveResult with U of shape {shape}"
        elif not np.all(np.isfinite(U)):
            status, what = "non_finite_controls", "controls with NaN or inf"
        else:
            return res
        log.warning(
            "k=%d uav=%d %s: solver returned %s; using the shifted plan", k, self.uav_id, part, what
        )
        return self._failed_result(problem, warm, status, f"solver returned {what}")

    @staticmethod
    def _failed_result(
        problem: MPCProblem, warm: np.ndarray, status: str, message: str
    ) -> SolveResult:
        """A failed subproblem result that holds the warm start (the shifted plan)."""
        ev = problem.evaluate(warm)
        return SolveResult(
            x=problem.free_part(warm),
            U=np.array(warm, dtype=float),
            fun=ev.cost,
            fun_xy=ev.cost_xy,
            fun_z=ev.cost_z,
            violation=ev.violation,
            feasible=ev.feasible,
            success=False,
            status=status,
            message=" ".join(message.splitlines()),
            nit=0,
            nfev=0,
            wall_time=0.0,
            fallback="shifted_plan",
            trajectory=ev.trajectory,
        )

    def _fallback(
        self,
        problem: MPCProblem,
        plan: np.ndarray,
        warm: np.ndarray,
        x0: np.ndarray,
        results: list[SolveResult],
    ) -> tuple[np.ndarray, Evaluation, str | None]:
        """Steps 2-4 of the chain (module docstring): (plan, its evaluation, fallback name)."""
        fb = next((r.fallback for r in results if r.fallback), None)
        if np.all(np.isfinite(plan)):
            ev = problem.evaluate(plan)
            if ev.feasible:
                # a subproblem's "least_violation" did not survive: the final plan is feasible
                used = (r.fallback for r in results if r.fallback not in (None, "least_violation"))
                return plan, ev, next(used, None)
        else:
            ev = None
        ev_w = problem.evaluate(warm)
        if ev_w.feasible:
            return warm, ev_w, "shifted_plan"
        cands = [
            (warm, ev_w, "shifted_plan"),
            (problem.hold_plan(), None, "hold"),
            (self._brake_plan(problem, x0), None, "brake"),
        ]
        if ev is not None:
            cands.insert(0, (plan, ev, fb or "least_violation"))
        best = None
        for U, e, name in cands:
            e = e if e is not None else problem.evaluate(U)
            if best is None or problem.hazard_key(e) < problem.hazard_key(best[1]):
                best = (U, e, name)
        U, e, name = best  # type: ignore[misc]
        if name in (None, "first_feasible"):
            name = "least_violation"
        return U, e, name

    def _brake_plan(self, problem: MPCProblem, x0: np.ndarray) -> np.ndarray:
        """The last resort: per step of the control horizon, at the predicted state, the
        model's :meth:`~swarmpc.framework.core.protocols.MotionModel.brake_control` within the
        admissible box of eq. 5 (for the paper's model: slowest admissible speed, current
        yaw, level off), so the plan is within the rate limits."""
        m, dt = self.model, self.dt
        U = np.zeros((problem.control_horizon, m.n_u))
        x = np.asarray(x0, dtype=float)
        for s in range(len(U)):
            lo, hi = m.admissible_box(x, dt)
            U[s] = np.clip(m.brake_control(x, lo, hi, dt), lo, hi)
            x = m.step_batch(x, U[s], dt)
        return U

    def _assemble(self, x0, p0, ref, horizon, acts, plans, warm, t) -> dict:
        """Everything of the problem that does not depend on which controls are free."""
        s = self.settings
        rp = s.protection_radius
        ns = max(horizon, self.safety_steps)  # the hard rows' horizon (docs/safety.md)
        # obstacles whose clearance can matter within the safety horizon: the signed
        # distance is 1-Lipschitz and the UAV moves at most step_reach per sample, so an
        # obstacle farther than N_s step_reach + R^p (+ half a sub-step of the continuous
        # rows, + one step of slack) cannot bring a clearance row above zero (culled rows
        # would all be negative: same cost, same violation); a moving obstacle closes in by
        # at most |v| dt per sample more
        clear_idx, clear_flags, motion = [], [], []
        for j, (o, (vel, per_step, convex)) in enumerate(
            zip(self.obstacles, self._obs_motion, strict=True)
        ):
            sd = float(o.signed_distance_at(p0, t))
            closing = self.step_reach + per_step
            if sd > (ns + 1) * closing + rp:
                continue
            # no growth: the clearance measured at k, less the bias of the regularised norms
            # (a distance is measured at most NORM_BIAS_M long): a UAV resting on a surface
            # is asked for the clearance it truly has, not 1e-7 m more (which a solver
            # moving along the surface may not be able to restore)
            margin = (
                rp
                if s.intrusion_rule == "strict"
                else min(rp, max(sd - NORM_BIAS_M, s.intrusion_floor))
            )
            clear_idx.append(j)
            clear_flags.append((1.0, margin, convex))
            motion.append((*o.displacement(t), *(vel * self.dt)))
        ws = self._workspace_bounds(p0)
        xy, xy_drift, zt, z_drift = [], [], [], []  # active terms, their motion per step
        for o, a in zip(self.obstacles, acts, strict=True):
            if a.xy_term is not None:
                xy.append(a.xy_term)
                xy_drift.append(o.velocity[:2] * self.dt)
            if a.z_term is not None:
                # the target altitude of eqs. 13, 15, 18 kept inside the altitude band the
                # workspace rows allow (docs/safety.md, "Workspace"): a climb over an obstacle
                # under a ceiling pulls to the ceiling band, not through it (no-op unbounded)
                target, weight = a.z_term
                zt.append((min(max(target, ws[4]), ws[5]), weight))
                z_drift.append(o.velocity[2] * self.dt)
        # higher-priority neighbours that can interact (eqs. 19-20, hard separation along
        # each step): this UAV is within s step_reach of p0 at step s, so a plan q with
        # |q(s) - p0| > (s + 1) step_reach + |q(s+1) - q(s)| + the required separation at
        # every s can neither bring a separation row above zero nor switch its terms on;
        # culling it leaves cost and violation unchanged
        nom = self._nominal(x0, warm, ns)
        nb = nbf = None
        if plans:  # all plans at once (n, N_s + 1, 3)
            Q = _extend_all([q for q, _, _ in plans], ns)
            extra = np.array([e for _, e, _ in plans], dtype=float)
            dist = np.linalg.norm(Q - p0, axis=2)
            hop = np.zeros(dist.shape)
            hop[:, :-1] = np.linalg.norm(np.diff(Q, axis=1), axis=2)
            slack = self.step_reach * (np.arange(ns + 1) + 1) + hop + self.interaction_distance
            kept = np.flatnonzero(~np.all(dist > slack + extra[:, None], axis=1))
            if len(kept):
                gap = np.linalg.norm(nom[None, : horizon + 1] - Q[kept, : horizon + 1], axis=2)
                rows_only = np.array([plans[i][2] for i in kept], dtype=bool)
                d_now = dist[kept, 0]
                near = (d_now < s.uav_activation) | (np.min(gap, axis=1) < s.uav_activation)
                need = 2 * rp + extra[kept]
                nb = Q[kept]
                nbf = np.empty((len(kept), 3))
                nbf[:, 0] = ~rows_only & near  # the terms of eqs. 19-20 on
                nbf[:, 1] = 1.0
                nbf[:, 2] = need if s.intrusion_rule == "strict" else np.minimum(need, d_now)
        return {
            "x0": x0,
            "ref": ref,
            "horizon": horizon,
            "safety_horizon": ns,
            "workspace": ws,
            "clear_kinds": [self._obs_kinds[j] for j in clear_idx],
            "clear_params": self._obs_params[clear_idx] if clear_idx else None,
            "clear_flags": np.array(clear_flags) if clear_flags else None,
            "clear_motion": np.array(motion) if motion else None,
            "xy_drift": np.array(xy_drift) if xy_drift else None,
            "z_drift": np.array(z_drift) if z_drift else None,
            "xy": np.array(xy) if xy else None,
            "z": np.array(zt) if zt else None,
            "nb": nb,
            "nbf": nbf,
        }

    def _workspace_bounds(self, p0: np.ndarray) -> np.ndarray:
        """``[x_min, x_max, y_min, y_max, z_min, z_max]`` the positions must keep (m): the
        workspace moved inwards by R^p; with ``intrusion_rule = "no_growth"`` a UAV already
        closer than R^p to a side may not get closer (the rule of the obstacles)."""
        rp = self.settings.protection_radius
        r = self.workspace.row()
        lo = r[0::2] + rp
        hi = r[1::2] - rp
        if self.settings.intrusion_rule != "strict":
            lo = np.minimum(lo, p0)
            hi = np.maximum(hi, p0)
        out = np.empty(6)
        out[0::2], out[1::2] = lo, hi
        return out

    def _nominal(self, x0: np.ndarray, U: np.ndarray, horizon: int) -> np.ndarray:
        ix, iy, iz = self.model.position_indices
        out = np.zeros((horizon + 1, 3))
        x = np.asarray(x0, float)
        out[0] = x[[ix, iy, iz]]
        for t in range(horizon):
            x = self.model.step_batch(x, U[min(t, len(U) - 1)], self.dt)
            out[t + 1] = x[[ix, iy, iz]]
        return out

    def _problem(self, base: dict, free, ufix, tag) -> MPCProblem:
        return MPCProblem(
            model=self.model,
            dt=self.dt,
            x0=base["x0"],
            ref=base["ref"],
            horizon=base["horizon"],
            control_horizon=self.settings.control_horizon,
            free=free,
            ufix=ufix,
            weights=self.weights,
            term_params=self.term_params,
            kind_table=self.kind_table,
            clearance_kinds=base["clear_kinds"],
            clearance_params=base["clear_params"],
            clearance_flags=base["clear_flags"],
            xy_terms=base["xy"],
            z_terms=base["z"],
            neighbours=base["nb"],
            neighbour_flags=base["nbf"],
            feasibility_tolerance=self.settings.feasibility_tolerance,
            xy_drift=base["xy_drift"],
            z_drift=base["z_drift"],
            clearance_motion=base["clear_motion"],
            safety_horizon=base["safety_horizon"],
            substeps=self.settings.clearance_substeps,
            hazard_order=self.settings.hazard_order,
            workspace_bounds=base["workspace"],
            tag=tag,
        )


def reference_rows(settings: Any, model: MotionModel, dt: float) -> int:
    """Reference rows a controller uses from sample k on (what the simulator passes):
    ``max(N_p) + 1`` for the MPC (eq. 23), extended to ``2 d^d / step_reach`` samples ahead
    for the reference rule of walls and groups (:mod:`swarmpc.obstacles.groups`, step 4):
    the formation slot far enough ahead to see an opening from the detection distance at
    half the fastest speed."""
    hmax = max(settings.horizon_long, settings.horizon_short)
    look = int(math.ceil(2.0 * settings.detection_distance / max_step_displacement(model, dt)))
    return max(hmax + 1, look + 1)


def max_step_displacement(model: MotionModel, dt: float) -> float:
    """Largest distance (m) a UAV of ``model`` moves in one sample of ``dt`` s: ``dt`` times
    the model's :meth:`~swarmpc.framework.core.protocols.MotionModel.max_speed` (the paper's model:
    ``dt hypot(v_max, max |lambda|)``, eq. 3 with the Table 5 bounds; infinite for a model
    without a speed bound, which culls nothing)."""
    return float(dt * model.max_speed())


def _extend_all(qs: Sequence[np.ndarray], horizon: int) -> np.ndarray:
    """Neighbours' planned positions (each (m_i, 3)) brought to ``horizon + 1`` samples,
    shape (n, horizon + 1, 3): cut, or extended at the last planned velocity
    (constant-velocity extrapolation). Plans of one length are extended all at once (a
    swarm's plans have one or two lengths: this step's and the previous step's)."""
    lengths = [len(q) for q in qs]
    if len(set(lengths)) == 1:
        return _extend(np.stack(qs), horizon)
    out = np.empty((len(qs), horizon + 1, 3))
    by_length: dict[int, list[int]] = {}
    for i, m in enumerate(lengths):
        by_length.setdefault(m, []).append(i)
    for idx in by_length.values():
        out[idx] = _extend(np.stack([qs[i] for i in idx]), horizon)
    return out


def _extend(q: np.ndarray, horizon: int) -> np.ndarray:
    """Planned positions (n, m, 3) brought to ``horizon + 1`` samples (see
    :func:`_extend_all`)."""
    m = q.shape[1]
    if m >= horizon + 1:
        return q[:, : horizon + 1]
    vel = q[:, -1] - q[:, -2] if m >= 2 else np.zeros((len(q), 3))
    extra = q[:, -1:] + vel[:, None, :] * np.arange(1, horizon + 2 - m)[None, :, None]
    return np.concatenate([q, extra], axis=1)

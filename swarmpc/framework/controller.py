"""Swarm and single-UAV MPC controllers (sections 3-4 of the paper).

Per step and UAV: activation of the obstacle terms from the state at k, horizon switch
(eq. 23), priority rules (section 3.3), problem assembly, semi-decoupled or coupled solve,
and the documented fallback chain. No global state, no printing.

Fallback chain (recorded per step in :attr:`UAVRecord.fallback`): the solver's answer when
feasible; else the solver's own fallback (PIO family: the first feasible candidate of the
initialisation, section 4.2 step 6); else the previous plan shifted by one step if it is
feasible; else, among the solver's answer, the shifted plan, the hold-the-state plan and a
braking / level-hold plan, the one of least violation (all inside the rate limits by
construction of the admissible box).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.priority import horizon_for, priority_order, threat_level
from swarmpc.framework.problem import Evaluation, MPCProblem
from swarmpc.framework.protocols import Activation, MotionModel, Obstacle, Solver, SolveResult
from swarmpc.framework.settings import MPCSettings

log = logging.getLogger(__name__)


@dataclasses.dataclass
class UAVRecord:
    """What the controller decided for one UAV at one step.

    Attributes
    ----------
    control
        Applied control U(k), shape (n_u,).
    plan
        Control sequence (N_m, n_u) of which ``control`` is the first row.
    trajectory
        Predicted states (N_p + 1, n_x) under ``plan``.
    horizon, priority
        N_p used and priority rank (1 = highest).
    active
        ``(obstacle name, mode)`` of each obstacle whose avoidance term is on.
    cost, violation, feasible
        Shared-definition figures of ``plan``.
    status
        ``"ok"``; ``"recovered:<status>"`` when a subproblem's solver failed but the final
        plan is feasible; else the failing solver status (or ``"infeasible"``).
    fallback
        None, or which fallback of the chain produced ``plan``.
    solve_time
        Wall time of the solves of this UAV at this step (s).
    results
        The raw solver results (one per subproblem).
    """

    control: np.ndarray
    plan: np.ndarray
    trajectory: np.ndarray
    horizon: int
    priority: int
    active: list[tuple[str, str]]
    cost: float
    violation: float
    feasible: bool
    status: str
    fallback: str | None
    solve_time: float
    results: list[SolveResult]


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
        Solver plugin instance.
    dt
        Sample period (s).
    seed
        Seed of every random draw (per UAV and step: ``default_rng([seed, k, i])``).
    problem_hook
        Called with ``(problem, meta)`` for every subproblem before it is solved, ``meta`` =
        ``{"k", "uav", "part", "warm_start"}`` (``part`` is ``"xy"``, ``"z"`` or ``"xyz"``):
        records the MPC instances for the same-instance validation and the benchmarks.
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
    ) -> None:
        self.model = model
        self.problem_hook = problem_hook
        self.obstacles = tuple(obstacles)
        self.settings = settings
        self.solver = solver
        self.dt = float(dt)
        self.seed = int(seed)
        self.kind_table = tuple(sorted({type(o) for o in self.obstacles}, key=lambda c: c.kind))
        self._prev_plans: dict[int, np.ndarray] = {}
        self._obs_params = (
            np.array([o.parameter_row() for o in self.obstacles])
            if self.obstacles
            else np.zeros((0, Obstacle.PARAM_WIDTH))
        )
        self._obs_kinds = [self.kind_table.index(type(o)) for o in self.obstacles]
        s = settings
        self.weights = np.array(
            [*s.q_xy, s.q_z, *s.q_xy_terminal, s.q_z_terminal, *s.r_xy, s.r_z], dtype=float
        )
        self.term_params = np.array(
            [s.r_obs_xy, s.protection_radius, s.barrier_epsilon, s.r_uav_xy, s.r_uav_z]
        )
        vmax = getattr(model, "v_max", 15.0)
        lmax = max(abs(getattr(model, "lambda_min", -5.0)), abs(getattr(model, "lambda_max", 5.0)))
        #: distance (m) a UAV can cover within the long horizon (culling radius)
        self.reach = (vmax + lmax) * self.dt * (max(s.horizon_long, s.horizon_short) + 1)

    def reset(self) -> None:
        """Forget the previous plans (start of a new run)."""
        self._prev_plans.clear()

    # ---------------------------------------------------------------------------------
    def step(
        self, k: int, states: np.ndarray, reference: np.ndarray, leader_state: np.ndarray
    ) -> list[UAVRecord]:
        """Controls of every UAV at sample ``k``.

        Parameters
        ----------
        k
            Sample index (seeds the random draws).
        states
            Current states, shape (n_uav, n_x).
        reference
            Desired x, y, z, psi of every UAV over the longest horizon, shape
            (n_uav, max(N_p) + 1, 4).
        leader_state
            Virtual leader state (n_x,) (priority rule 2).

        Returns
        -------
        list of UAVRecord
            One per UAV, in UAV order.
        """
        states = np.asarray(states, dtype=float)
        n = states.shape[0]
        s = self.settings
        ix, iy, iz = self.model.position_indices
        pos = states[:, [ix, iy, iz]]
        acts = [[o.activation(states[i], s) for o in self.obstacles] for i in range(n)]
        horizons = [horizon_for(a, s.detection_rule, s.horizon_long, s.horizon_short) for a in acts]
        threat = np.array([threat_level(a, self.obstacles) for a in acts])
        lpos = np.asarray(leader_state, float)[[ix, iy, iz]]
        d_leader = np.linalg.norm(pos - lpos, axis=1)
        d_slot = np.linalg.norm(pos - reference[:, 0, :3], axis=1)
        order = priority_order(threat, d_leader, d_slot)
        records: list[UAVRecord | None] = [None] * n
        plans: dict[int, np.ndarray] = {}  # positions (N_p + 1, 3) of UAVs solved this step
        for rank, i in enumerate(order, start=1):
            rec = self._solve_one(k, i, states, reference[i], horizons[i], rank, acts[i], plans)
            records[i] = rec
            plans[i] = rec.trajectory[:, [ix, iy, iz]]
            self._prev_plans[i] = rec.plan
        return records  # type: ignore[return-value]

    # ---------------------------------------------------------------------------------
    def _warm_start(self, i: int, x0: np.ndarray) -> np.ndarray:
        nm = self.settings.control_horizon
        prev = self._prev_plans.get(i)
        if prev is None or prev.shape[0] != nm:
            return np.tile(self.model.hold_control(x0), (nm, 1))
        return np.vstack([prev[1:], prev[-1:]])  # shifted by one step, last control held

    def _solve_one(
        self,
        k: int,
        i: int,
        states: np.ndarray,
        ref_full: np.ndarray,
        horizon: int,
        rank: int,
        acts: list[Activation],
        plans: dict[int, np.ndarray],
    ) -> UAVRecord:
        s = self.settings
        x0 = states[i]
        ix, iy, iz = self.model.position_indices
        p0 = x0[[ix, iy, iz]]
        ref = ref_full[: horizon + 1]
        warm = self._warm_start(i, x0)
        base = self._assemble(x0, p0, ref, horizon, acts, plans, warm)
        rng = np.random.default_rng([self.seed, k, i])
        t0 = time.perf_counter()
        results: list[SolveResult] = []
        if s.decoupling == "semi":
            # xy subproblem first, with the altitude commands of the shifted previous plan;
            # then z with the new xy commands (section 4.2, semi-decoupled model)
            pxy = self._problem(base, free=(0, 1), ufix=warm, tag=(i, "xy"))
            self._record(pxy, k, i, warm)
            rxy = self.solver.solve(pxy, warm, rng)
            results.append(rxy)
            pz = self._problem(base, free=(2,), ufix=rxy.U, tag=(i, "z"))
            self._record(pz, k, i, rxy.U)
            rz = self.solver.solve(pz, rxy.U, rng)
            results.append(rz)
            plan = rz.U
        else:
            pc = self._problem(base, free=tuple(range(self.model.n_u)), ufix=warm, tag=(i, "xyz"))
            self._record(pc, k, i, warm)
            rc = self.solver.solve(pc, warm, rng)
            results.append(rc)
            plan = rc.U
        solve_time = time.perf_counter() - t0
        full = self._problem(base, free=tuple(range(self.model.n_u)), ufix=plan, tag=(i, "eval"))
        plan, ev, fallback = self._fallback(full, plan, warm, x0, results)
        failed = [str(r.status) for r in results if not r.success]
        if ev.feasible:
            status = "ok" if not failed else f"recovered:{failed[0]}"
        else:
            status = failed[0] if failed else "infeasible"
        # the applied control always lies in the admissible box of eq. 5 (rate limits and
        # the next state's bounds): an infeasible plan never breaks Table 5 when applied
        lo, hi = self.model.admissible_box(x0, self.dt)
        control = np.clip(plan[0], lo, hi)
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
        )

    def _record(self, problem: MPCProblem, k: int, i: int, warm: np.ndarray) -> None:
        if self.problem_hook is not None:
            meta = {"k": k, "uav": i, "part": problem.tag[1], "warm_start": warm.copy()}
            self.problem_hook(problem, meta)

    def _fallback(
        self,
        problem: MPCProblem,
        plan: np.ndarray,
        warm: np.ndarray,
        x0: np.ndarray,
        results: list[SolveResult],
    ) -> tuple[np.ndarray, Evaluation, str | None]:
        fb = next((r.fallback for r in results if r.fallback), None)
        if np.all(np.isfinite(plan)):
            ev = problem.evaluate(plan)
            if ev.feasible:
                return plan, ev, fb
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
            if best is None or e.violation < best[1].violation:
                best = (U, e, name)
        U, e, name = best  # type: ignore[misc]
        if name in (None, "first_feasible"):
            name = "least_violation"
        return U, e, name

    def _brake_plan(self, problem: MPCProblem, x0: np.ndarray) -> np.ndarray:
        """Slowest admissible speed, current yaw, level hold: the last resort (decoded inside
        the admissible box, so within the rate limits)."""
        z = np.full(problem.n_free, 0.5)
        nf = len(problem.free)
        for sidx in range(problem.control_horizon):
            for f, ci in enumerate(problem.free):
                if ci == 0:  # speed command at the bottom of its box
                    z[sidx * nf + f] = 0.0
        return problem.decode(z)

    # ---------------------------------------------------------------------------------
    def _assemble(self, x0, p0, ref, horizon, acts, plans, warm) -> dict:
        """Everything of the problem that does not depend on which controls are free."""
        s = self.settings
        rp = s.protection_radius
        # obstacles whose clearance can matter within the horizon (culling by reach)
        clear_idx, clear_flags = [], []
        for j, o in enumerate(self.obstacles):
            sd = float(o.signed_distance(p0))
            if sd > self.reach + rp:
                continue
            margin = rp if s.intrusion_rule == "strict" else min(rp, sd)
            clear_idx.append(j)
            clear_flags.append((1.0, margin))
        xy = [a.xy_term for a in acts if a.xy_term is not None]
        zt = [a.z_term for a in acts if a.z_term is not None]
        # higher-priority neighbours within reach (eqs. 19-20, hard separation)
        nom = self._nominal(x0, warm, horizon)
        nbs, flags = [], []
        for q in plans.values():
            qq = _extend(q, horizon)
            d_now = float(np.linalg.norm(qq[0] - p0))
            if d_now > 2 * self.reach + 2 * rp:
                continue
            d_pred = float(np.min(np.linalg.norm(nom - qq, axis=1)))
            term = d_now < s.uav_activation or d_pred < s.uav_activation
            sep = 2 * rp if s.intrusion_rule == "strict" else min(2 * rp, d_now)
            nbs.append(qq)
            flags.append((1.0 if term else 0.0, 1.0, sep))
        return {
            "x0": x0,
            "ref": ref,
            "horizon": horizon,
            "clear_kinds": [self._obs_kinds[j] for j in clear_idx],
            "clear_params": self._obs_params[clear_idx] if clear_idx else None,
            "clear_flags": np.array(clear_flags) if clear_flags else None,
            "xy": np.array(xy) if xy else None,
            "z": np.array(zt) if zt else None,
            "nb": np.array(nbs) if nbs else None,
            "nbf": np.array(flags) if flags else None,
        }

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
        p = MPCProblem(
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
        )
        p.tag = tag
        return p


def _extend(q: np.ndarray, horizon: int) -> np.ndarray:
    """A neighbour's planned positions (m, 3) brought to ``horizon + 1`` samples: cut, or
    extended at the last planned velocity (constant-velocity extrapolation)."""
    if len(q) >= horizon + 1:
        return q[: horizon + 1]
    vel = q[-1] - q[-2] if len(q) >= 2 else np.zeros(3)
    extra = q[-1] + vel * np.arange(1, horizon + 2 - len(q))[:, None]
    return np.vstack([q, extra])

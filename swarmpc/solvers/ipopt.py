"""CasADi/IPOPT: the gradient-based reference solver of the same MPC problem.

The NLP is the kernel of :mod:`swarmpc.framework.core.kernel` traced on SX symbols
(:func:`swarmpc.framework.core.problem.symbolic_problem`): decision = the free controls in
physical units, parameters = everything that changes between steps, rows ``g <= 0``. One
``nlpsol`` is built per problem structure and reused; it is warm-started from the given plan
(the shifted previous plan) and from the multipliers of the previous solve of the same UAV
subproblem.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
import threading
import time
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.problem import deb_better, padded, symbolic_problem
from swarmpc.framework.core.protocols import Solver, SolveResult

log = logging.getLogger(__name__)

#: IPOPT return statuses that count as converged
SUCCESS_STATUSES = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

#: IPOPT's own "acceptable" termination (its defaults), as :class:`IpoptSolver` options: the
#: termination of the validation's reference optimum
#: (:func:`swarmpc.validation.same_instance.reference_solver`); the acceptable constraint
#: violation is held to ``constr_viol_tol`` (IPOPT's default 0.01 is not used)
IPOPT_ACCEPTABLE_DEFAULTS = {
    "acceptable_iter": 15,
    "acceptable_tol": 1e-6,
    "acceptable_obj_change_tol": 1e20,
    "acceptable_compl_inf_tol": 1e-2,
}


@dataclasses.dataclass(frozen=True, kw_only=True)
class IpoptSolver(Solver):
    """IPOPT through CasADi's ``nlpsol``.

    Parameters
    ----------
    max_iter
        IPOPT iteration cap.
    max_wall_time
        IPOPT wall-time cap per solve (s); default 60. ``max_iter`` is the cap that binds in
        practice and it is deterministic; the wall-time cap is a safety net only, because a
        solve that stops on it depends on the machine's speed and load (measured on the
        6-UAV forest course with a 5 s cap: two runs of the same seed differed, min clearance
        1.50 m in one and 1.58 m in the other).
    tol, constr_viol_tol
        IPOPT convergence and constraint tolerances (the reported feasibility uses the
        problem's shared tolerance).
    warm_start_multipliers
        Reuse the multipliers of the previous solve of the same UAV subproblem (the
        problem's ``tag``) when it had the same structure; kept per tag, for its latest
        structure only, so that the answer never depends on which ``nlpsol`` instances the
        cache still holds. A problem without a tag is solved without memory (the same answer
        for the same call, the solver contract).
    print_level
        IPOPT print level (0 = silent).
    max_structures
        How many ``nlpsol`` instances (one per problem structure) are kept; the least recently
        used one is dropped beyond it. Each instance holds
        its SX graph and IPOPT's buffers (tens of MB on a forest course), so an unbounded
        cache grows to gigabytes over a long flight among many obstacles.
    acceptable_iter, acceptable_tol, acceptable_obj_change_tol, acceptable_compl_inf_tol
        IPOPT's "acceptable" termination (a converged status, ``Solved_To_Acceptable_Level``):
        after ``acceptable_iter`` consecutive iterations that keep the constraints to
        ``constr_viol_tol``, complementarity to ``acceptable_compl_inf_tol``, the overall
        error below ``acceptable_tol`` and the objective within a relative
        ``acceptable_obj_change_tol``: the iterates have stalled on a feasible point. The
        clearance rows take maxima and minima of sub-step bounds (docs/safety.md), so at a
        solution on a kink the dual residual does not vanish and IPOPT would otherwise spend
        its whole ``max_iter`` at a point whose objective no longer changes (measured on the
        first 20 s of the paper run with IPOPT's own acceptable defaults,
        :data:`IPOPT_ACCEPTABLE_DEFAULTS`: 17 of 240 solves ran to 200 iterations, among
        them one with the objective constant to 8 digits from the 31st and one oscillating
        in the 7th digit at mu = 1e-4; 3 of 240 with the shipped rule;
        ``python benchmarks/ipopt_profile.py --closed-loop 20``). Over the whole paper
        mission 14 of 1200 calls still run to 200 iterations, oscillating at a kink by a few
        1e-6 of the objective; an objective change of 1e-5 ends them (1 of 1200, the mission
        0.82x the time) but was not kept: with it IPOPT stopped the point mass of
        ``paper_double_integrator`` in front of mountain area 2 for good (final formation
        error 364 m against 0.002 m; README, "Performance").
        ``acceptable_iter = 0`` switches acceptable termination off.
    relax_tolerated_rows
        Rows that the warm start breaks by less than the problem's feasibility tolerance
        (together at most a quarter of it) are handed to IPOPT with the warm start's value as
        their bound instead of 0: a row that the free controls cannot change (a UAV resting on
        the boundary of its required clearance under the no-growth rule, where the 1e-7 m
        regularisation of the norms leaves it at +1e-7) is otherwise infeasible to IPOPT's
        tighter ``constr_viol_tol`` and every solve of it runs to ``max_iter``. The answer
        is judged by the shared problem definition as always.
    warm_start_init_point
        Start IPOPT's interior point warm (its ``warm_start_init_point``): the barrier
        parameter at ``warm_mu_init`` instead of 0.1, pushed ``warm_bound_push`` from the
        bounds, from the previous solve's multipliers where they exist and from zeros
        otherwise. The initial plan is the shifted previous plan, near the answer, so a
        cold barrier wastes iterations: measured on 60 paper instances solved independently
        (no multipliers, with the other options above), 6 iterations median against 17 and
        the objective never higher than the cold start's by more than 4.4e-11 relative (one
        instance 3.1e-3 lower); in closed loop the multipliers of the previous step add to
        it (``python benchmarks/ipopt_profile.py --closed-loop 20``). Without this option
        the multipliers passed to ``nlpsol`` are ignored by IPOPT.
    retry_cold
        When the warm-started solve ends at an infeasible (or non-finite) point, solve once
        more from the hold-the-state plan without multipliers (documented fallback: on the
        paper run some warm-started "Infeasible_Problem_Detected" statuses were local failures
        that the cold start resolves).

    Notes
    -----
    The answer is the best by Deb's rules of: the warm-started solution, the cold restart's
    and the warm start itself. Its ``fallback`` is None for a converged solution (warm or
    cold), ``"last_iterate"`` for the final point of a solve that did not converge (e.g.
    ``Maximum_Iterations_Exceeded``, ``Maximum_WallTime_Exceeded``), ``"warm_start"`` for the
    warm start, and ``"least_violation"`` when none is feasible; ``status`` is IPOPT's return
    status (of the cold restart when only that converged).
    """

    name: ClassVar[str] = "ipopt"
    preferred_decoupling: ClassVar[str] = "coupled"
    max_iter: int = 200
    max_wall_time: float = 60.0
    tol: float = 1e-8
    constr_viol_tol: float = 1e-8
    warm_start_multipliers: bool = True
    print_level: int = 0
    retry_cold: bool = True
    max_structures: int = 24
    acceptable_iter: int = 5
    acceptable_tol: float = 1.0
    acceptable_obj_change_tol: float = 1e-6
    acceptable_compl_inf_tol: float = 1e-3
    relax_tolerated_rows: bool = True
    warm_start_init_point: bool = True
    warm_mu_init: float = 1e-4
    warm_bound_push: float = 1e-6
    _state: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f, low in (("max_iter", 1), ("max_structures", 1), ("acceptable_iter", 0)):
            n = getattr(self, f)
            if isinstance(n, bool) or not isinstance(n, int) or n < low:
                raise ConfigurationError(
                    f"must be an integer >= {low}, got {n!r}", "solver.options." + f
                )
        for f in (
            "max_wall_time",
            "tol",
            "constr_viol_tol",
            "acceptable_tol",
            "acceptable_obj_change_tol",
            "acceptable_compl_inf_tol",
            "warm_mu_init",
            "warm_bound_push",
        ):
            v = getattr(self, f)
            if not (math.isfinite(v) and v > 0):
                raise ConfigurationError(f"must be > 0, got {v!r}", "solver.options." + f)
        self._state["lock"] = threading.Lock()

    def options(self) -> dict[str, Any]:
        return {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "_state"
        }

    def _nlpsol_options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": self.print_level,
            "ipopt.sb": "yes",
            "ipopt.max_iter": self.max_iter,
            "ipopt.max_wall_time": self.max_wall_time,
            "ipopt.tol": self.tol,
            "ipopt.constr_viol_tol": self.constr_viol_tol,
        }
        if self.acceptable_iter > 0:
            opts |= {
                "ipopt.acceptable_iter": self.acceptable_iter,
                "ipopt.acceptable_tol": self.acceptable_tol,
                "ipopt.acceptable_obj_change_tol": self.acceptable_obj_change_tol,
                "ipopt.acceptable_compl_inf_tol": self.acceptable_compl_inf_tol,
                "ipopt.acceptable_constr_viol_tol": self.constr_viol_tol,
            }
        else:
            opts["ipopt.acceptable_iter"] = 0
        if self.warm_start_init_point:
            opts |= {
                "ipopt.warm_start_init_point": "yes",
                "ipopt.mu_init": self.warm_mu_init,
                "ipopt.warm_start_bound_push": self.warm_bound_push,
                "ipopt.warm_start_mult_bound_push": self.warm_bound_push,
            }
        return opts

    def _solver_for(self, problem: Any):
        ca = require("casadi")
        key = problem.structure_key()
        cache: collections.OrderedDict = self._state.setdefault(
            "solvers", collections.OrderedDict()
        )
        if key in cache:
            cache.move_to_end(key)
        else:
            sym = symbolic_problem(problem)
            nlp = {"x": sym.x, "p": sym.p, "f": sym.f, "g": sym.g}
            built = self._state.get("built", 0)
            self._state["built"] = built + 1
            cache[key] = ca.nlpsol(f"mpc_{built}", "ipopt", nlp, self._nlpsol_options())
            while len(cache) > self.max_structures:
                cache.popitem(last=False)
        return cache[key], key

    def _row_bounds(self, sproblem: Any, guess: np.ndarray) -> np.ndarray | float:
        """IPOPT's upper bounds of the rows (``relax_tolerated_rows``): 0, or the warm
        start's own value for rows it breaks by a tolerated amount."""
        if not self.relax_tolerated_rows:
            return 0.0
        rows = sproblem.evaluate(guess).rows
        pos = np.where(np.isfinite(rows), np.maximum(rows, 0.0), np.inf)
        if not np.any(pos > 0.0) or pos.sum() > 0.25 * sproblem.feasibility_tolerance:
            return 0.0
        return pos

    def solve(self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator):
        t0 = time.perf_counter()
        sproblem = padded(problem)  # shared structure: no rebuild inside the closed loop
        solver, key = self._solver_for(sproblem)
        guess = problem.hold_plan() if warm_start is None else np.asarray(warm_start, float)
        if guess.shape != (problem.control_horizon, problem.n_u) or not np.all(np.isfinite(guess)):
            guess = problem.hold_plan()
        p = sproblem.parameter_vector()
        # multipliers are remembered per tagged subproblem (the controller tags each UAV's
        # subproblems), for its latest structure only; an untagged problem is solved afresh
        sub = getattr(problem, "tag", None)
        mults = self._state.setdefault("multipliers", {})
        memory = mults.get(sub) if self.warm_start_multipliers and sub is not None else None
        warm_mults = memory[1] if memory is not None and memory[0] == key else None
        ubg = self._row_bounds(sproblem, guess)
        status, nit, x, lam = self._run(solver, problem.free_part(guess), p, warm_mults, ubg)
        candidates = []  # (U, its evaluation, fallback tag): an unconverged point is a fallback

        def add(xs: np.ndarray, tag: str | None) -> None:
            U = problem.full_controls(xs)
            candidates.append((U, problem.evaluate(U), tag))

        if np.all(np.isfinite(x)):
            add(x, None if status in SUCCESS_STATUSES else "last_iterate")
        if self.retry_cold and not (candidates and candidates[0][1].feasible):
            hold = problem.hold_plan()
            status2, nit2, x2, lam2 = self._run(
                solver, problem.free_part(hold), p, None, self._row_bounds(sproblem, hold)
            )
            nit += nit2
            if np.all(np.isfinite(x2)):
                add(x2, "cold_restart" if status2 in SUCCESS_STATUSES else "last_iterate")
            if status2 in SUCCESS_STATUSES:
                status, lam = status2, lam2
        if lam is not None and self.warm_start_multipliers and sub is not None:
            mults[sub] = (key, lam)
        converged = status in SUCCESS_STATUSES
        candidates.append((guess, problem.evaluate(guess), "warm_start"))
        best_U, best_ev, fallback = None, None, None
        for U, ev, tag in candidates:
            if best_ev is None or deb_better(ev, best_ev):
                best_U, best_ev, fallback = U, ev, tag
        if best_ev is not None and not best_ev.feasible:
            fallback = "least_violation"
        elif fallback == "cold_restart":
            fallback = None  # a converged cold start is IPOPT's own answer
        return SolveResult(
            x=problem.free_part(best_U),
            U=best_U,
            fun=best_ev.cost,
            fun_xy=best_ev.cost_xy,
            fun_z=best_ev.cost_z,
            violation=best_ev.violation,
            feasible=best_ev.feasible,
            success=converged and best_ev.feasible,
            status=status,
            message=status,
            nit=nit,
            nfev=nit,
            wall_time=time.perf_counter() - t0,
            fallback=fallback,
            trajectory=best_ev.trajectory,
        )

    def _run(
        self,
        solver: Any,
        x0: np.ndarray,
        p: np.ndarray,
        mults: tuple | None = None,
        ubg: np.ndarray | float = 0.0,
    ):
        """One nlpsol call: (status, iterations, x, (lam_g, lam_x) or None)."""
        args: dict[str, Any] = {"x0": x0, "p": p, "lbg": -np.inf, "ubg": ubg}
        if mults is not None:
            args["lam_g0"], args["lam_x0"] = mults
        with self._state["lock"]:
            try:
                sol = solver(**args)
            except RuntimeError as exc:  # CasADi raises on evaluation errors
                log.debug("nlpsol raised: %s", " ".join(str(exc).splitlines()))
                return f"error:{type(exc).__name__}", 0, np.full(x0.shape, np.nan), None
            stats = solver.stats()
        lam = (np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel())
        return (
            str(stats.get("return_status", "unknown")),
            int(stats.get("iter_count", 0)),
            np.array(sol["x"], dtype=float).ravel(),
            lam,
        )

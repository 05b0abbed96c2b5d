"""scipy's differential evolution as a swarmpc solver (registered as ``"scipy_de"``).

The search runs in swarmpc's normalised coordinates: ``z`` in [0, 1]^n_free, which
:meth:`MPCProblem.decode <swarmpc.framework.core.problem.MPCProblem.decode>` maps into the
state-dependent admissible control box, so every candidate scipy proposes respects the
control bounds. The objective is the penalised cost ``F(z) = J + penalty * violation`` of the
problem's shared definition (J of eqs. 21-22, the violation summed over the hard-constraint
rows), evaluated by the problem's compiled member evaluator
(``problem.kernels.member_eval``, the function swarmpc's own population solvers call, about
6 us per candidate) column by column of the (n_free, S) batch that scipy's vectorised mode
hands over once per generation.

The answer is the best candidate by Deb's feasibility rules
(:func:`swarmpc.framework.core.problem.deb_better`) over *every* evaluated candidate, the seeded
warm start and hold plan included; its cost, violation and feasibility are recomputed by
:meth:`MPCProblem.evaluate` before they are returned.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, ClassVar

import numpy as np
from scipy.optimize import differential_evolution
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.problem import deb_better
from swarmpc.framework.core.protocols import Solver, SolveResult
from swarmpc.framework.core.schema import check_choice, check_flag, check_integer, check_number

#: scipy's mutation strategies (``differential_evolution(strategy=...)``)
STRATEGIES = (
    "best1bin",
    "best1exp",
    "best2bin",
    "best2exp",
    "rand1bin",
    "rand1exp",
    "rand2bin",
    "rand2exp",
    "randtobest1bin",
    "randtobest1exp",
    "currenttobest1bin",
    "currenttobest1exp",
)
#: initial population layouts drawn from the ``rng`` passed to ``solve``
INITS = ("latinhypercube", "random")
_PATH = "solver.options."


@dataclasses.dataclass(frozen=True)
class Candidate:
    """One evaluated candidate: normalised coordinates ``z`` (n_free,), cost J, violation."""

    z: np.ndarray
    cost: float
    violation: float
    feasible: bool


class PenalisedObjective:
    """Vectorised objective ``F = J + penalty * violation`` of one problem for scipy.

    Keeps the Deb-best candidate of everything it evaluated (:attr:`best`) and the number of
    candidates evaluated (:attr:`nfev`; scipy counts one per vectorised call).

    Parameters
    ----------
    problem
        The :class:`~swarmpc.framework.core.problem.MPCProblem`.
    penalty
        Weight of the violation in F.
    """

    def __init__(self, problem: Any, penalty: float) -> None:
        self._member_eval = problem.kernels.member_eval
        self._args = problem.numba_args()
        self._tolerance = problem.feasibility_tolerance
        self._penalty = penalty
        self.best: Candidate | None = None
        self.nfev = 0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """F of the candidates in the columns of ``X`` (n_free, S): shape (S,)."""
        Z = np.clip(np.ascontiguousarray(np.asarray(X, dtype=float).T), 0.0, 1.0)
        out = np.array([self._member_eval(z, self._args) for z in Z], dtype=float).reshape(-1, 2)
        bad = ~np.all(np.isfinite(out), axis=1)
        cost = np.where(bad, math.inf, out[:, 0])
        violation = np.where(bad, math.inf, out[:, 1])
        self.nfev += len(Z)
        self._keep_best(Z, cost, violation)
        return cost + self._penalty * violation

    def _keep_best(self, Z: np.ndarray, cost: np.ndarray, violation: np.ndarray) -> None:
        feasible = violation <= self._tolerance
        # Deb's rules within the batch: the cheapest feasible one, else the least violation
        key = np.where(feasible, cost, math.inf) if feasible.any() else violation
        i = int(np.argmin(key))
        cand = Candidate(Z[i].copy(), float(cost[i]), float(violation[i]), bool(feasible[i]))
        if self.best is None or deb_better(cand, self.best):
            self.best = cand


@dataclasses.dataclass(frozen=True, kw_only=True)
class DifferentialEvolutionSolver(Solver):
    """``scipy.optimize.differential_evolution`` on the normalised MPC problem.

    The defaults give APCMPIO's budget (Table 8: 50 pigeons, 50 + 10 iterations, the
    landmark phase halving the flock: 2611 evaluations per solve): 50 candidates, the initial
    population and 51 generations, 50 * 52 = 2600 evaluations, every generation run
    (``tol = 0``; scipy's default ``tol = 0.01`` stopped after 4 to 23 generations on
    swarmpc's contract problems and left larger gaps).

    Parameters
    ----------
    popsize
        Total population size S (>= 5). Not scipy's ``popsize``, which multiplies the
        dimension: the initial population is passed to scipy as an (S, n_free) array, which
        fixes its size whatever n_free is (3 for a z subproblem, 9 for a coupled one).
    maxiter
        Generations after the initial population (scipy's ``maxiter``, >= 0).
    tol, atol
        scipy's convergence test: stop when ``std(F) <= atol + tol * |mean(F)|`` over the
        population (>= 0; both 0 by default: every generation runs, a fixed budget).
    mutation
        Differential weight F in [0, 2], or a pair ``(low, high)`` for dithering (scipy's
        default ``(0.5, 1.0)``).
    recombination
        Crossover probability CR in [0, 1] (scipy's default 0.7).
    strategy
        One of :data:`STRATEGIES` (scipy's default ``"best1bin"``).
    init
        ``"latinhypercube"`` (one candidate per stratum of every coordinate) or ``"random"``
        (uniform), drawn from the ``rng`` passed to :meth:`solve`.
    penalty
        Weight of the violation in ``F = J + penalty * violation`` (> 0; 1e6 as swarmpc's
        population solvers). The returned candidate itself follows Deb's rules.
    polish
        Run scipy's L-BFGS-B polish on F at the end (off: F has kinks where constraint rows
        become active and the polish evaluations are not batched).
    seed_warm_start, seed_hold
        Replace the first candidates of the initial population by the encoded warm start
        (the shifted previous plan) and the hold-the-current-state plan.
    """

    name: ClassVar[str] = "scipy_de"
    popsize: int = 50
    maxiter: int = 51
    tol: float = 0.0
    atol: float = 0.0
    mutation: float | tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    strategy: str = "best1bin"
    init: str = "latinhypercube"
    penalty: float = 1.0e6
    polish: bool = False
    seed_warm_start: bool = True
    seed_hold: bool = True

    def __post_init__(self) -> None:
        check_integer(self.popsize, _PATH + "popsize", 5, why="scipy needs 5 candidates")
        check_integer(self.maxiter, _PATH + "maxiter", 0)
        check_number(self.tol, _PATH + "tol", lo=0.0)
        check_number(self.atol, _PATH + "atol", lo=0.0)
        check_number(self.recombination, _PATH + "recombination", lo=0.0, hi=1.0)
        check_choice(self.strategy, _PATH + "strategy", STRATEGIES)
        check_choice(self.init, _PATH + "init", INITS)
        check_number(self.penalty, _PATH + "penalty", lo=0.0, strict_lo=True)
        for flag in ("polish", "seed_warm_start", "seed_hold"):
            check_flag(getattr(self, flag), _PATH + flag)
        object.__setattr__(self, "mutation", _mutation(self.mutation))

    def initial_population(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> np.ndarray:
        """Initial population in normalised coordinates, shape (popsize, n_free).

        Latin hypercube: coordinate j of candidate i is ``(pi_j(i) + u_ij) / S`` with a
        random permutation pi_j of the S strata and uniform u; then the encoded warm start
        (when given, of shape (N_m, n_u) and finite) and hold plan replace the first rows.
        """
        S, n = self.popsize, problem.n_free
        if self.init == "latinhypercube":
            pop = (np.argsort(rng.random((S, n)), axis=0) + rng.random((S, n))) / S
        else:
            pop = rng.random((S, n))
        seeds = []
        if self.seed_warm_start and warm_start is not None:
            ws = np.asarray(warm_start, dtype=float)
            if ws.shape == (problem.control_horizon, problem.n_u) and np.all(np.isfinite(ws)):
                seeds.append(problem.encode(ws))
        if self.seed_hold:
            seeds.append(problem.encode(problem.hold_plan()))
        if seeds:
            pop[: len(seeds)] = seeds
        return pop

    def solve(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> SolveResult:
        """Minimise F over [0, 1]^n_free from a seeded population; the Deb-best candidate.

        Parameters
        ----------
        problem
            The :class:`~swarmpc.framework.core.problem.MPCProblem`.
        warm_start
            Full control sequence (N_m, n_u) to seed, or None.
        rng
            Draws the initial population, then scipy's seed: the same generator state gives
            the same answer.
        """
        t0 = time.perf_counter()
        init = self.initial_population(problem, warm_start, rng)
        objective = PenalisedObjective(problem, self.penalty)
        de = differential_evolution(
            objective,
            [(0.0, 1.0)] * problem.n_free,
            strategy=self.strategy,
            maxiter=self.maxiter,
            tol=self.tol,
            atol=self.atol,
            mutation=self.mutation,
            recombination=self.recombination,
            rng=int(rng.integers(2**31 - 1)),
            polish=self.polish,
            init=init,
            updating="deferred",
            vectorized=True,
        )
        z = objective.best.z  # the initial population is always evaluated
        U = problem.decode(np.where(np.isfinite(z), z, 0.5))
        ev = problem.evaluate(U)
        what = "feasible" if ev.feasible else "no feasible candidate; least violation applied"
        return SolveResult(
            x=problem.free_part(U),
            U=U,
            fun=ev.cost,
            fun_xy=ev.cost_xy,
            fun_z=ev.cost_z,
            violation=ev.violation,
            feasible=ev.feasible,
            success=ev.feasible,
            status="feasible" if ev.feasible else "no_feasible_candidate",
            message=f"{what} (scipy: {de.message})",
            nit=int(de.nit),
            nfev=objective.nfev,
            wall_time=time.perf_counter() - t0,
            fallback=None if ev.feasible else "least_violation",
            trajectory=ev.trajectory,
            extra={"scipy_success": bool(de.success), "scipy_fun": float(de.fun)},
        )


def _mutation(value: Any) -> float | tuple[float, float]:
    """``mutation`` as a float or a (low, high) pair of floats in [0, 2] (ConfigurationError)."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ConfigurationError(
                f"must be a number or a pair [low, high], got {value!r}", _PATH + "mutation"
            )
        low, high = (check_number(v, _PATH + "mutation", lo=0.0, hi=2.0) for v in value)
        return (min(low, high), max(low, high))
    return check_number(value, _PATH + "mutation", lo=0.0, hi=2.0)

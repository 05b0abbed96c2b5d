"""Shared base of the population solvers (PIO family, PSO): normalised coordinates, seeding,
incumbent rule and the result / fallback logic.

The search runs in coordinates normalised to the state-dependent admissible control box
(docs/paper_reading.md, Section 4: the Cauchy scale p = 1 and the map-compass factor then mean
the same for a speed in m/s and a yaw in rad). Each candidate is decoded to controls and
evaluated by the shared compiled kernel (:func:`swarmpc.framework.core.kernel.member_eval`); the
incumbent is chosen by Deb's feasibility rules (feasible beats infeasible; among feasible the
lower cost; among infeasible the lower violation), which is the paper's "global best" with its
step 6 check.
The result's status is ``"feasible"`` or ``"no_feasible_candidate"`` (the least violation is
then returned, fallback ``"least_violation"``).
"""

from __future__ import annotations

import abc
import dataclasses
import threading
import time
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.mathops import specialise
from swarmpc.framework.core.protocols import Solver, SolveResult
from swarmpc.framework.core.schema import check_integer, check_number
from swarmpc.solvers import _loops as L

_COMPILED: dict[Any, dict[str, Any]] = {}
_LOCK = threading.Lock()


def compiled_loops(member_eval: Any) -> dict[str, Any]:
    """The numba-compiled search loops of :mod:`swarmpc.solvers._loops` for one problem
    kernel (``member_eval``: :attr:`swarmpc.framework.core.problem.CompiledKernels.member_eval`),
    compiled once per process or loaded from the disk cache."""
    with _LOCK:
        if member_eval not in _COMPILED:
            _COMPILED[member_eval] = _compiled_loops(member_eval)
        return _COMPILED[member_eval]


def _compiled_loops(member_eval: Any) -> dict[str, Any]:
    helpers = {}
    for name in ("_better", "_cauchy", "_clip01", "_roulette", "_sort_by"):
        helpers[name] = specialise(getattr(L, name), "numba", nogil=True)
    helpers["member_eval"] = member_eval
    helpers["_evaluate"] = specialise(L._evaluate, "numba", dict(helpers), nogil=True)
    return {
        name: specialise(getattr(L, name), "numba", helpers, nogil=True)
        for name in ("pio_family_loop", "pso_loop")
    }


@dataclasses.dataclass(frozen=True, kw_only=True)
class PopulationSolver(Solver):
    """Base class: seeding, search in [0, 1]^M, decoding and the result record.

    Parameters
    ----------
    population
        Number of candidates Ñ (Table 8: 50).
    penalty
        Weight of the violation in the scalar fitness F = J + penalty * violation that the
        operators use (weights of the landmark centre, adaptive weight, roulette). The
        incumbent itself follows Deb's rules.
    seed_warm_start
        Seed one candidate with the warm start (the shifted previous plan).
    seed_hold
        Seed one candidate with the hold-the-current-state plan (it mattered;
        docs/paper_reading.md, Section 4.2, initialisation).
    """

    name: ClassVar[str] = ""
    population: int = 50
    penalty: float = 1.0e6
    seed_warm_start: bool = True
    seed_hold: bool = True

    def __post_init__(self) -> None:
        check_integer(self.population, "solver.options.population", 2)
        check_number(self.penalty, "solver.options.penalty", lo=0.0, strict_lo=True)

    def _initial(self, problem: Any, warm_start: np.ndarray | None, rng) -> np.ndarray:
        m = problem.n_free
        pop = rng.uniform(0.0, 1.0, size=(self.population, m))
        k = 0
        if self.seed_warm_start and warm_start is not None:
            ws = np.asarray(warm_start, dtype=float)
            if ws.shape == (problem.control_horizon, problem.n_u) and np.all(np.isfinite(ws)):
                pop[k] = problem.encode(ws)
                k += 1
        if self.seed_hold and k < self.population:
            pop[k] = problem.encode(problem.hold_plan())
        return np.ascontiguousarray(pop)

    @abc.abstractmethod
    def _search(self, problem: Any, pop0: np.ndarray, seed: int) -> tuple:
        """Run the compiled search: returns (best_z, first_feasible_z or None, nfev, nit)."""

    def solve(self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator):
        t0 = time.perf_counter()
        pop0 = self._initial(problem, warm_start, rng)
        seed = int(rng.integers(0, 2**31 - 1))
        best_z, ff_z, nfev, nit = self._search(problem, pop0, seed)
        best_z = np.where(np.isfinite(best_z), best_z, 0.5)
        U = problem.decode(best_z)
        ev = problem.evaluate(U)
        fallback = None
        if not ev.feasible and ff_z is not None:
            # section 4.2 step 6: apply the first feasible solution recorded at initialisation
            U_ff = problem.decode(ff_z)
            ev_ff = problem.evaluate(U_ff)
            if ev_ff.feasible:
                U, ev, fallback = U_ff, ev_ff, "first_feasible"
        msg = "feasible" if ev.feasible else "no feasible candidate; least violation applied"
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
            message=msg,
            nit=int(nit),
            nfev=int(nfev),
            wall_time=time.perf_counter() - t0,
            fallback=fallback if ev.feasible else "least_violation",
            trajectory=ev.trajectory,
        )

"""The pigeon-inspired family: PIO (eqs. 1-2), CMPIO (ref. 45) and APCMPIO (eqs. 24-31).

One configurable class (nevergrad style); the three registered solvers are configured
instances of it. Defaults are Table 8 with the reading of its shifted rows in
docs/paper_reading.md, Table 8 (solver rows).
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Literal

import numpy as np

from swarmpc.framework.core.schema import check_choice, check_integer, check_number
from swarmpc.solvers.population import PopulationSolver, compiled_loops


@dataclasses.dataclass(frozen=True, kw_only=True)
class PIOFamily(PopulationSolver):
    """Pigeon-inspired optimisation with switches for the CMPIO and APCMPIO operators.

    Parameters
    ----------
    iterations_phase1, iterations_phase2
        N_p1max = 50 (map and compass), N_p2max = 10 (landmark), Table 8.
    map_compass_factor
        S = 0.02 (eq. 1).
    cauchy_scale
        p = 1 (eqs. 26-31), in normalised coordinates.
    mutation
        ``"none"`` (PIO), ``"stagnation"`` (CMPIO: Cauchy mutation of every pigeon when the
        best fitness improved by less than alpha over the last N iterations), ``"adaptive"``
        (APCMPIO: roulette-selected round(Ñ p_m) pigeons in phase 1, a random p_m share in
        phase 2).
    mutation_probability
        p_m = 0.06 (Table 8; docs/paper_reading.md, Table 8 (solver rows)).
    adaptive_weight
        Use eq. 25's adaptive weight in the velocity update (APCMPIO).
    omega_min, omega_max
        1.0 and 1.5 (Table 8; docs/paper_reading.md, Table 8 (solver rows)).
    elitist_phase2
        APCMPIO's phase 2: parents = best half, children = parents moved towards the parents'
        weighted centre (eq. 31), next population = best half of parents and children.
    stagnation_window_phase1, stagnation_threshold_phase1
        CMPIO N_p_1 = 3 and alpha_1 = 2 (Table 8).
    stagnation_window_phase2, stagnation_threshold_phase2
        CMPIO N_p_2 = 2 and alpha_2 = 0.02 (Table 8).
    population_floor
        Phase 2 halves the population (eq. 2) down to this floor (at least 2, so that the
        landmark operator still has a centre; docs/paper_reading.md, eqs. 1-2).
    fitness_epsilon
        The landmark centre weights pigeons by 1 / (F + epsilon) (docs/paper_reading.md,
        eqs. 2 and 31).
    """

    name: ClassVar[str] = "pio_family"
    iterations_phase1: int = 50
    iterations_phase2: int = 10
    map_compass_factor: float = 0.02
    cauchy_scale: float = 1.0
    mutation: Literal["none", "stagnation", "adaptive"] = "none"
    mutation_probability: float = 0.06
    adaptive_weight: bool = False
    omega_min: float = 1.0
    omega_max: float = 1.5
    elitist_phase2: bool = False
    stagnation_window_phase1: int = 3
    stagnation_threshold_phase1: float = 2.0
    stagnation_window_phase2: int = 2
    stagnation_threshold_phase2: float = 0.02
    population_floor: int = 2
    fitness_epsilon: float = 1e-9

    def __post_init__(self) -> None:
        super().__post_init__()
        path = "solver.options."
        for f in (
            "iterations_phase1",
            "iterations_phase2",
            "stagnation_window_phase1",
            "stagnation_window_phase2",
        ):
            check_integer(getattr(self, f), path + f, 0)
        check_integer(self.population_floor, path + "population_floor", 1, self.population)
        check_choice(self.mutation, path + "mutation", ("none", "stagnation", "adaptive"))
        check_number(self.mutation_probability, path + "mutation_probability", lo=0.0, hi=1.0)
        check_number(self.omega_min, path + "omega_min", lo=0.0, strict_lo=True)
        check_number(self.omega_max, path + "omega_max", lo=self.omega_min, why="omega_min")
        for f in ("map_compass_factor", "cauchy_scale", "fitness_epsilon"):
            check_number(getattr(self, f), path + f, lo=0.0)

    def _search(self, problem: Any, pop0: np.ndarray, seed: int) -> tuple:
        loop = compiled_loops(problem.kernels.member_eval)["pio_family_loop"]
        mode = {"none": 0, "stagnation": 1, "adaptive": 2}[self.mutation]
        best, _bc, _bv, ff, has_ff, nfev, nit = loop(
            problem.numba_args(),
            pop0,
            seed,
            self.iterations_phase1,
            self.iterations_phase2,
            self.map_compass_factor,
            self.cauchy_scale,
            self.mutation_probability,
            self.omega_min,
            self.omega_max,
            self.adaptive_weight,
            mode,
            self.elitist_phase2,
            self.stagnation_window_phase1,
            self.stagnation_threshold_phase1,
            self.stagnation_window_phase2,
            self.stagnation_threshold_phase2,
            self.penalty,
            problem.feasibility_tolerance,
            self.population_floor,
            self.fitness_epsilon,
        )
        return best, (ff if has_ff else None), nfev, nit


@dataclasses.dataclass(frozen=True, kw_only=True)
class PIO(PIOFamily):
    """Basic PIO (ref. 42, eqs. 1-2)."""

    name: ClassVar[str] = "pio"


@dataclasses.dataclass(frozen=True, kw_only=True)
class CMPIO(PIOFamily):
    """Cauchy-mutation PIO (ref. 45): stagnation-triggered Cauchy mutation in both phases."""

    name: ClassVar[str] = "cmpio"
    mutation: Literal["none", "stagnation", "adaptive"] = "stagnation"


@dataclasses.dataclass(frozen=True, kw_only=True)
class APCMPIO(PIOFamily):
    """Adaptive perception Cauchy-mutation PIO (the paper's algorithm, eqs. 24-31)."""

    name: ClassVar[str] = "apcmpio"
    mutation: Literal["none", "stagnation", "adaptive"] = "adaptive"
    adaptive_weight: bool = True
    elitist_phase2: bool = True

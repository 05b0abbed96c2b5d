"""Particle swarm optimisation, the comparison baseline of the paper (ref. 56, Table 8)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.solvers.population import PopulationSolver, compiled_loops


@dataclasses.dataclass(frozen=True, kw_only=True)
class PSO(PopulationSolver):
    """Global-best PSO in normalised coordinates.

    Parameters
    ----------
    iterations
        N_c = 60 (Table 8).
    inertia
        r_PSO = 1 (Table 8).
    c1, c2
        Acceleration factors 1.5, 1.5 (Table 8).
    velocity_clamp
        Largest velocity per coordinate in normalised units. With inertia 1 an unclamped PSO
        diverges; the paper gives no clamp, so this is our reading: 0.2.
    """

    name: ClassVar[str] = "pso"
    iterations: int = 60
    inertia: float = 1.0
    c1: float = 1.5
    c2: float = 1.5
    velocity_clamp: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        if (
            isinstance(self.iterations, bool)
            or not isinstance(self.iterations, int)
            or (self.iterations < 0)
        ):
            raise ConfigurationError("must be an integer >= 0", "solver.options.iterations")
        for f in ("inertia", "c1", "c2", "velocity_clamp"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigurationError(
                    f"must be a finite number >= 0, got {v!r}", "solver.options." + f
                )

    def _search(self, problem: Any, pop0: np.ndarray, seed: int) -> tuple:
        loop = compiled_loops(problem.kernels.member_eval)["pso_loop"]
        best, _bc, _bv, ff, has_ff, nfev, nit = loop(
            problem.numba_args(),
            pop0,
            seed,
            self.iterations,
            self.inertia,
            self.c1,
            self.c2,
            self.velocity_clamp,
            problem.feasibility_tolerance,
        )
        return best, (ff if has_ff else None), nfev, nit

"""``apcmpio+ipopt``: APCMPIO's best answer polished by IPOPT (a hybrid baseline).

The metaheuristic finds the basin (it explores the whole admissible box), the gradient solver
converges to the local optimum inside it. Both work on the same problem definition; the
returned answer is the better of the two by Deb's rules (feasible beats infeasible, then the
lower cost), so the hybrid is never worse than APCMPIO alone on the shared cost.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.problem import deb_better
from swarmpc.framework.core.protocols import Solver, SolveResult
from swarmpc.solvers.ipopt import IpoptSolver
from swarmpc.solvers.pio_family import APCMPIO


@dataclasses.dataclass(frozen=True, kw_only=True)
class APCMPIOThenIpopt(Solver):
    """APCMPIO (eqs. 24-31) followed by IPOPT warm-started from APCMPIO's best.

    Parameters
    ----------
    apcmpio
        Options of the APCMPIO stage (defaults: Table 8).
    ipopt
        Options of the IPOPT stage (defaults of :class:`~swarmpc.solvers.ipopt.IpoptSolver`;
        its multiplier warm start is off by default here, the primal start comes from
        APCMPIO).
    """

    name: ClassVar[str] = "apcmpio+ipopt"
    #: like IPOPT alone: the polished xy subproblem with a fixed altitude plan hugs the
    #: clearance and separation rows (measured in closed loop: separation down to 3.33 m
    #: semi-decoupled); coupled, the polish sees all three controls
    preferred_decoupling: ClassVar[str] = "coupled"
    apcmpio: dict = dataclasses.field(default_factory=dict)
    ipopt: dict = dataclasses.field(default_factory=dict)
    _stages: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        for key, cls, defaults in (
            ("apcmpio", APCMPIO, {}),
            ("ipopt", IpoptSolver, {"warm_start_multipliers": False, "retry_cold": False}),
        ):
            opts = getattr(self, key)
            if not isinstance(opts, dict):
                raise ConfigurationError(
                    f"must be a table of {cls.name} options, got {opts!r}", f"solver.options.{key}"
                )
            try:
                self._stages[key] = cls(**{**defaults, **opts})
            except TypeError as exc:
                raise ConfigurationError(str(exc), f"solver.options.{key}") from None

    def options(self) -> dict[str, Any]:
        return {"apcmpio": dict(self.apcmpio), "ipopt": dict(self.ipopt)}

    def solve(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        first = self._stages["apcmpio"].solve(problem, warm_start, rng)
        second = self._stages["ipopt"].solve(problem, first.U, rng)
        best = second if deb_better(second, first) else first
        return dataclasses.replace(
            best,
            success=first.success or second.success,
            status=f"apcmpio:{first.status}|ipopt:{second.status}",
            message=f"best of APCMPIO ({first.message}) and IPOPT ({second.message})",
            nit=first.nit + second.nit,
            nfev=first.nfev + second.nfev,
            wall_time=time.perf_counter() - t0,
        )

"""Plugin classes for the registry and contract tests (a stand-in for a third-party package).

Entry points in the tests point here (``plugin_fixtures:GoodSolver`` ...). Nothing in this
module imports a heavy dependency.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from swarmpc.framework.core.mathops import fabs, sin
from swarmpc.framework.core.protocols import MotionModel, Solver, SolveResult

# --- solvers ----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class FakeEvaluation:
    """What ``MPCProblem.evaluate`` returns, reduced to the fields the contract reads."""

    cost: float
    violation: float
    feasible: bool


class FakeProblem:
    """A tiny MPC-like problem: minimise |U - target|^2 subject to U <= limit.

    Same attributes as :class:`swarmpc.framework.core.problem.MPCProblem` that ``check_solver``
    uses: ``n_free``, ``control_horizon``, ``n_u``, ``evaluate(U)``, ``hold_plan()``.
    """

    def __init__(self, control_horizon: int = 3, n_u: int = 2, limit: float = 0.5):
        self.control_horizon = control_horizon
        self.n_u = n_u
        self.n_free = control_horizon * n_u
        self.limit = limit
        self.target = np.linspace(-1.0, 1.0, self.n_free).reshape(control_horizon, n_u)

    def evaluate(self, U: np.ndarray) -> FakeEvaluation:
        U = np.asarray(U, dtype=float).reshape(self.control_horizon, self.n_u)
        cost = float(np.sum((U - self.target) ** 2))
        violation = float(np.sum(np.maximum(U - self.limit, 0.0)))
        return FakeEvaluation(cost=cost, violation=violation, feasible=violation <= 1e-9)

    def hold_plan(self) -> np.ndarray:
        return np.zeros((self.control_horizon, self.n_u))


def _result(problem: FakeProblem, U: np.ndarray, t0: float, nfev: int) -> SolveResult:
    ev = problem.evaluate(U)
    return SolveResult(
        x=U.ravel().copy(),
        U=U,
        fun=ev.cost,
        fun_xy=ev.cost,
        fun_z=0.0,
        violation=ev.violation,
        feasible=ev.feasible,
        success=ev.feasible,
        status=0,
        message="ok",
        nit=1,
        nfev=nfev,
        wall_time=time.perf_counter() - t0,
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class GoodSolver(Solver):
    """Random search drawing only from the given generator: honours the solver contract."""

    name = "fixture_good"
    samples: int = 64

    def solve(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        best = problem.hold_plan() if warm_start is None else np.array(warm_start, dtype=float)
        best_f = problem.evaluate(best)
        for _ in range(self.samples):
            cand = np.minimum(best + 0.3 * rng.standard_normal(best.shape), problem.limit)
            ev = problem.evaluate(cand)
            if ev.cost < best_f.cost:
                best, best_f = cand, ev
        return _result(problem, best, t0, self.samples + 1)


class SloppySolver(Solver):
    """Breaks the contract: unseeded randomness, stale cost, negative nfev."""

    name = "fixture_sloppy"

    def solve(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> SolveResult:
        t0 = time.perf_counter()
        U = np.random.default_rng().standard_normal((problem.control_horizon, problem.n_u))
        res = _result(problem, U, t0, -1)
        res.fun += 1.0
        return res


class NotASolver:
    """Has a ``solve`` method but does not subclass Solver."""

    name = "not_a_solver"

    def solve(self, problem, warm_start, rng):  # pragma: no cover - never called
        raise NotImplementedError


#: not a class at all
not_a_class = 42


# --- motion models --------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True, kw_only=True)
class IntegratorModel(MotionModel):
    """x(k+1) = x(k) + tau u(k) on (x, y, z, psi) with |u_i| <= u_max: honours the contract."""

    name = "integrator"
    state_names = ("x", "y", "z", "psi")
    control_names = ("ux", "uy", "uz", "upsi")
    position_indices = (0, 1, 2)
    yaw_index = 3
    n_constraint_rows = 4
    constraint_row_names = ("|ux| <= u_max", "|uy| <= u_max", "|uz| <= u_max", "|upsi| <= u_max")

    u_max: float = 2.0

    @classmethod
    def example_state(cls) -> np.ndarray:
        return np.array([1.0, 2.0, 3.0, 0.5])

    def parameter_vector(self, dt: float) -> np.ndarray:
        return np.array([dt, self.u_max])

    @staticmethod
    def step(x, u, mp):
        return (x[0] + mp[0] * u[0], x[1] + mp[0] * u[1], x[2] + mp[0] * u[2], x[3] + mp[0] * u[3])

    @staticmethod
    def constraint_rows(x, xn, u, mp):
        return (fabs(u[0]) - mp[1], fabs(u[1]) - mp[1], fabs(u[2]) - mp[1], fabs(u[3]) - mp[1])

    @staticmethod
    def control_box(x, mp):
        return (-mp[1], mp[1], -mp[1], mp[1], -mp[1], mp[1], -mp[1], mp[1])

    def hold_control(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(4)

    def kinematics(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the velocity is the control, not a state: between commands the model is at rest
        X = np.asarray(X, dtype=float)
        return X[..., :3], np.zeros(X.shape[:-1] + (3,))

    def state_from_kinematics(self, position, speed, heading, climb_rate) -> np.ndarray:
        return np.array([*np.asarray(position, dtype=float), heading])


class BrokenModel(IntegratorModel):
    """Breaks the model contract in several independent ways at once."""

    name = "broken"
    n_constraint_rows = 5  # != len(constraint_row_names)
    yaw_index = 7  # out of range

    def step(self, x, u, mp):  # not a staticmethod
        return (x[0], x[1])

    @staticmethod
    def control_box(x, mp):  # infeasible midpoint: the box is centred on |u| = 3 > u_max
        return (3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0)


class NoExampleModel(IntegratorModel):
    """Lacks the ``example_state`` hook."""

    name = "no_example"
    example_state = None  # type: ignore[assignment]


class DriftingModel(IntegratorModel):
    """``step`` branches in Python on a value: fine in numpy/numba, impossible in CasADi."""

    name = "drifting"

    @staticmethod
    def step(x, u, mp):
        gain = 1.0 if float(x[3]) > 0 else 2.0  # Python if on a possibly symbolic value
        return (
            x[0] + mp[0] * u[0] * gain,
            x[1] + mp[0] * u[1],
            x[2] + mp[0] * u[2],
            x[3] + mp[0] * u[3] + 0.0 * sin(x[3]),
        )

"""Contract tests: every registered model, obstacle and solver against its plugin contract
(README, "Writing a plugin"; one definition, two consumers: numpy, numba and CasADi agree),
and the contract checkers themselves on deliberately broken plugins."""

from __future__ import annotations

import importlib.util
import warnings

import plugin_fixtures as pf  # tests/ is on sys.path (pytest rootdir-relative import)
import pytest

from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import PluginError
from swarmpc.framework.core.mathops import sqrt  # read by the test sdf functions
from swarmpc.framework.core.registry import PluginWarning
from swarmpc.framework.plugins.contracts import (
    ContractError,
    check_model,
    check_obstacle,
    check_solver,
)


def _plugin_or_skip(reg: registry.Registry, name: str) -> type:
    """The registered class; skip when its module does not exist (yet) in this checkout."""
    target = {r.name: r.target for r in reg.entries()}[name]
    module = target.split(":")[0]
    with reg.isolated(), warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        try:
            return reg.get(name)
        except PluginError as exc:
            cause = exc.__cause__
            if (
                isinstance(cause, ModuleNotFoundError)
                and cause.name
                and (module == cause.name or module.startswith(cause.name + "."))
            ):
                pytest.skip(f"{reg.kind} '{name}': module {module} is not available")
            raise


# --- every registered plugin ----------------------------------------------------------------


@pytest.mark.parametrize("name", registry.models.names())
def test_model_contract(name):
    check_model(_plugin_or_skip(registry.models, name))


@pytest.mark.parametrize("name", registry.obstacles.names())
def test_obstacle_contract(name):
    check_obstacle(_plugin_or_skip(registry.obstacles, name))


def _contract_problems():
    if importlib.util.find_spec("swarmpc.framework.plugins.contract_instances") is None:
        pytest.skip(
            "swarmpc.framework.plugins.contract_instances (contract_problems) does not exist yet"
        )
    from swarmpc.framework.plugins.contract_instances import contract_problems

    return contract_problems()


@pytest.mark.parametrize("name", registry.solvers.names())
def test_solver_contract(name):
    problems = _contract_problems()
    check_solver(_plugin_or_skip(registry.solvers, name), problems=problems)


# --- the checkers themselves ----------------------------------------------------------------


def test_check_model_accepts_a_conforming_third_party_model():
    assert check_model(pf.IntegratorModel) is None
    assert check_model(pf.IntegratorModel(u_max=3.0)) is None


def test_check_model_lists_every_failure():
    with pytest.raises(ContractError) as exc:
        check_model(pf.BrokenModel)
    failures = exc.value.failures
    text = str(exc.value)
    assert "plugin_fixtures:BrokenModel violates the motion-model contract" in text
    assert any("yaw_index" in f for f in failures)
    assert any("n_constraint_rows (5)" in f for f in failures)
    assert any("step must be a @staticmethod" in f for f in failures)
    assert len(failures) >= 3
    assert isinstance(exc.value, PluginError)


def test_check_model_requires_example_state_hook():
    with pytest.raises(ContractError, match="missing hook: classmethod example_state"):
        check_model(pf.NoExampleModel)


def test_check_model_reports_infeasible_box_midpoint():
    class Infeasible(pf.IntegratorModel):
        name = "infeasible"

        @staticmethod
        def control_box(x, mp):
            return (3.0, 3.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0)

    with pytest.raises(ContractError, match=r"midpoint of control_box violate.*\|ux\|"):
        check_model(Infeasible)


def test_check_model_reports_a_box_its_rows_do_not_hold():
    """A box that no row holds would let IPOPT (physical units, rows only) plan outside it."""

    class Loose(pf.IntegratorModel):
        name = "loose"

        @staticmethod
        def constraint_rows(x, xn, u, mp):
            return (-1.0, -1.0, -1.0, -1.0)

    with pytest.raises(ContractError) as exc:
        check_model(Loose, fly=False)
    (failure,) = exc.value.failures
    assert failure.startswith("control_box is not held by constraint_rows")
    assert "ux past its lower bound -2; ux past its upper bound 2" in failure
    assert failure.endswith("add a row for each face of the box")


def test_check_model_catches_code_casadi_cannot_trace():
    with pytest.raises(ContractError) as exc:
        check_model(pf.DriftingModel)
    assert any("(casadi" in f for f in exc.value.failures)
    assert not any("(numba" in f for f in exc.value.failures)


def test_check_model_rejects_a_non_model():
    with pytest.raises(ContractError, match="not a subclass of .*MotionModel"):
        check_model(pf.GoodSolver)


def test_check_obstacle_reports_a_lossy_round_trip():
    sphere = pytest.importorskip("swarmpc.obstacles.sphere")

    class LossySphere(sphere.Sphere):
        def to_config(self):
            table = super().to_config()
            table["radius_m"] *= 2.0
            return table

    with pytest.raises(ContractError, match="does not round-trip"):
        check_obstacle(LossySphere)


def test_check_obstacle_needs_a_config_and_rejects_non_obstacles():
    sphere = pytest.importorskip("swarmpc.obstacles.sphere")

    class NoHook(sphere.Sphere):
        example_config = None  # type: ignore[assignment]

    with pytest.raises(ContractError, match="missing hook: classmethod example_config"):
        check_obstacle(NoHook)
    cfg = sphere.Sphere.example_config()
    assert check_obstacle(NoHook, example_config=cfg) is None
    with pytest.raises(ContractError, match="not a subclass of .*Obstacle"):
        check_obstacle(pf.IntegratorModel)


def test_check_obstacle_catches_sdf_backend_disagreement(monkeypatch):
    sphere = pytest.importorskip("swarmpc.obstacles.sphere")
    pytest.importorskip("casadi")
    from swarmpc.framework.core import mathops

    class Sphere2(sphere.Sphere):
        @staticmethod
        def sdf(px, py, pz, prm):  # a fresh function (specialise caches per function)
            dx = px - prm[0]
            dy = py - prm[1]
            dz = pz - prm[2]
            return sqrt(dx * dx + dy * dy + dz * dz) - prm[3]

    casadi_ns = mathops.namespace("casadi")
    exact = casadi_ns["sqrt"]
    monkeypatch.setitem(casadi_ns, "sqrt", lambda v: exact(v) * (1.0 + 1e-6))
    with pytest.raises(ContractError) as exc:
        check_obstacle(Sphere2)
    assert [f for f in exc.value.failures if "sdf (" in f] == [
        next(f for f in exc.value.failures if f.startswith("sdf (casadi) disagrees"))
    ]


def test_check_obstacle_refuses_a_steeper_or_farther_sdf():
    """The continuous clearance rows and verify need a 1-Lipschitz sdf that never exceeds the
    distance to the obstacle's geometry: a sphere's distance doubled breaks both, the distance
    to a ball of half the radius (the FCL geometry keeps the full one) the second."""
    sphere = pytest.importorskip("swarmpc.obstacles.sphere")
    pytest.importorskip("fcl")

    class Steep(sphere.Sphere):
        @staticmethod
        def sdf(px, py, pz, prm):
            dx, dy, dz = px - prm[0], py - prm[1], pz - prm[2]
            return 2.0 * (sqrt(dx * dx + dy * dy + dz * dz) - prm[3])

    class Far(sphere.Sphere):
        @staticmethod
        def sdf(px, py, pz, prm):
            dx, dy, dz = px - prm[0], py - prm[1], pz - prm[2]
            return sqrt(dx * dx + dy * dy + dz * dz) - 0.5 * prm[3]

    with pytest.raises(ContractError) as exc:
        check_obstacle(Steep)
    assert [f.split(":")[0] for f in exc.value.failures] == [
        "sdf is not 1-Lipschitz",
        "sdf exceeds the distance to fcl_geometry()",
    ]
    with pytest.raises(ContractError) as exc:
        check_obstacle(Far)
    (failure,) = exc.value.failures
    assert failure.startswith("sdf exceeds the distance to fcl_geometry()")
    assert failure.endswith("or a lower bound of it)")


def test_check_solver_on_a_toy_problem():
    problems = [pf.FakeProblem(), pf.FakeProblem(control_horizon=1, n_u=3)]
    assert check_solver(pf.GoodSolver, problems=problems) is None
    assert check_solver(pf.GoodSolver(samples=3), problems=problems, seed=5) is None


def test_check_solver_lists_every_failure():
    with pytest.raises(ContractError) as exc:
        check_solver(pf.SloppySolver, problems=[pf.FakeProblem()])
    text = str(exc.value)
    assert "plugin_fixtures:SloppySolver violates the solver contract" in text
    assert "but problem.evaluate(U).cost" in text
    assert "nfev must be >= 0" in text
    assert "same seed (0) returned different U" in text
    with pytest.raises(ContractError, match="not a subclass of .*Solver"):
        check_solver(pf.NotASolver, problems=[pf.FakeProblem()])

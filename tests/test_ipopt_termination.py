"""IPOPT's termination and start: the stall rule, the tolerated rows, the multiplier start,
and the no-growth clearance of a UAV resting on a surface (what made IPOPT run to max_iter)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.plugins.contract_instances import contract_problems

pytest.importorskip("casadi")


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("acceptable_iter", -1, "integer >= 0"),
        ("acceptable_iter", 2.5, "integer >= 0"),
        ("acceptable_tol", 0.0, "> 0"),
        ("acceptable_obj_change_tol", float("nan"), "> 0"),
        ("acceptable_compl_inf_tol", -1e-3, "> 0"),
        ("warm_mu_init", float("inf"), "> 0"),
        ("warm_bound_push", 0.0, "> 0"),
    ],
)
def test_a_bad_termination_option_names_its_field(field, value, allowed):
    from swarmpc.solvers.ipopt import IpoptSolver

    with pytest.raises(ConfigurationError) as err:
        IpoptSolver(**{field: value})
    assert f"solver.options.{field}" in str(err.value)
    assert allowed in str(err.value)


@dataclasses.dataclass
class _Rows:
    rows: np.ndarray


@dataclasses.dataclass
class _Problem:
    """What ``_row_bounds`` reads of a problem: its rows at a plan and the tolerance."""

    values: np.ndarray
    feasibility_tolerance: float = 1e-6

    def evaluate(self, U):
        return _Rows(np.asarray(self.values, float))


@pytest.mark.parametrize(
    ("rows", "expected"),
    [
        ([-1.0, 0.0, -0.5], 0.0),  # nothing broken: every bound 0
        ([-1.0, 1e-7, 5e-8], [0.0, 1e-7, 5e-8]),  # tolerated: the warm start's own values
        ([-1.0, 1e-7, 1e-7], [0.0, 1e-7, 1e-7]),  # together 2e-7, under a quarter of 1e-6
        ([-1.0, 2e-7, 1e-7], 0.0),  # together 3e-7, beyond a quarter of the tolerance: 0
        ([-1.0, 1e-3], 0.0),  # a real violation: IPOPT has to remove it
        ([np.nan, 1e-8], 0.0),  # a non-finite row: no relaxation
    ],
)
def test_only_rows_broken_within_the_tolerance_get_the_warm_starts_bound(rows, expected):
    from swarmpc.solvers.ipopt import IpoptSolver

    got = IpoptSolver()._row_bounds(_Problem(np.array(rows)), None)
    if np.isscalar(expected):
        assert np.isscalar(got) and got == expected
    else:
        np.testing.assert_array_equal(got, expected)
    assert IpoptSolver(relax_tolerated_rows=False)._row_bounds(_Problem(np.array(rows)), None) == 0


def test_a_second_solve_starts_from_the_first_ones_multipliers():
    from swarmpc.solvers.ipopt import SUCCESS_STATUSES, IpoptSolver

    problem = contract_problems()[0]
    problem.tag = ("uav", "xy")  # multipliers are remembered per tagged subproblem
    solver = IpoptSolver()
    first = solver.solve(problem, None, np.random.default_rng(0))
    assert set(solver._state["multipliers"]) == {("uav", "xy")}
    again = solver.solve(problem, first.U, np.random.default_rng(0))
    assert first.status in SUCCESS_STATUSES and again.status in SUCCESS_STATUSES
    # started at its own solution and multipliers, IPOPT has less left to do
    assert again.nit < first.nit
    assert again.fun == pytest.approx(first.fun, rel=1e-6, abs=1e-9)
    # the same second solve with IPOPT's cold interior point (multipliers ignored) needs more
    cold = IpoptSolver(warm_start_init_point=False)
    cold.solve(problem, None, np.random.default_rng(0))
    cold_again = cold.solve(problem, first.U, np.random.default_rng(0))
    assert cold_again.nit > again.nit
    assert cold_again.fun == pytest.approx(first.fun, rel=1e-6, abs=1e-9)


def test_a_uav_resting_on_a_surface_is_asked_for_no_more_clearance_than_it_has():
    """UAV1 of the paper starts at z = 6 m on top of jungle area 1 (height 6 m, radius 44 m
    around (28, 115)): its true clearance is 0. The no-growth rule must not ask for the
    1e-7 m by which the regularised norms overstate it (a row the solver cannot restore when
    it moves along the surface: IPOPT ran to max_iter on it)."""
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario

    sc = load_scenario(None, ["scenario.duration_s=0.5"])
    jungle = next(j for j, o in enumerate(sc.obstacles) if o.name == "jungle area 1")
    seen = []

    def hook(problem, meta):
        if meta["k"] == 0 and meta["uav"] == 0:
            seen.append(problem)

    simulate(sc, solver_name="apcmpio", problem_hook=hook)
    assert seen
    x, y, z = (seen[0].x0[i] for i in sc.model.position_indices)
    assert np.hypot(x - 28.0, y - 115.0) < 44.0 and z == pytest.approx(6.0)
    true_clearance = z - 6.0  # above the top face, inside its rim: the height above it
    for problem in seen:
        # the obstacle's rows are those whose parameter row is jungle area 1's (x, y, r, h)
        rows = [
            i
            for i, prm in enumerate(problem.clearance_params)
            if np.allclose(prm[:4], [28.0, 115.0, 44.0, 6.0])
        ]
        assert rows, f"jungle area 1 (obstacles[{jungle}]) has no clearance rows"
        for i in rows:
            assert problem.clearance_flags[i, 1] <= true_clearance + 1e-15

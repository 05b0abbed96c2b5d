"""Solver failures and the fallback chain, in the style of acados / PX4 tests.

Each case forces one failure mode (NaN warm start or previous plan, a plugin returning NaN or
raising, no feasible candidate, a start inside an obstacle's protection zone or too close to
another UAV, IPOPT's iteration and wall-time caps, stale neighbour data) and checks what a
guidance stack relies on: the applied control is finite, inside the admissible box of eq. 5
(``model.admissible_box``) and, applied to the model, breaks no Table 5 row; the plan and the
broadcast trajectory are finite; the status and fallback say what happened. A short closed
loop with failing plugins checks that every failure reaches ``RunResult``, ``trajectory.csv``
and the counts of ``summary.json``.
"""

from __future__ import annotations

import collections
import csv
import dataclasses
import json
import logging
import math

import numpy as np
import pytest

from swarmpc.framework.analysis.results import write_results
from swarmpc.framework.control.controller import SwarmController
from swarmpc.framework.control.simulator import make_solver, simulate
from swarmpc.framework.control.uav_controller import NeighbourPlan, UAVController
from swarmpc.framework.core.errors import ConfigurationError, MissingDependencyError
from swarmpc.framework.core.protocols import Solver, SolveResult
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.framework.mission.formation import desired_states
from swarmpc.obstacles.cylinder import Cylinder
from swarmpc.obstacles.hemisphere import Hemisphere
from swarmpc.obstacles.sphere import Sphere

POS = [0, 1, 4]  # x, y, z in the semi-decoupled state [x, y, v, psi, z, lambda]


@pytest.fixture(scope="module")
def paper():
    """The paper scenario cut to two steps (1 s)."""
    return load_scenario(None, ["scenario.duration_s=1.0"])


@pytest.fixture(scope="module")
def model(paper):
    return paper.model


# --- plugins that fail ---------------------------------------------------------------------


class NaNSolver(Solver):
    """Returns NaN controls and claims success."""

    name = "test_nan"

    def solve(self, problem, warm_start, rng):
        U = np.full((problem.control_horizon, problem.n_u), np.nan)
        return SolveResult(
            x=U[:, problem.free].ravel(),
            U=U,
            fun=0.0,
            fun_xy=0.0,
            fun_z=0.0,
            violation=0.0,
            feasible=True,
            success=True,
            status="ok",
            message="all fine (not really)",
            nit=1,
            nfev=1,
            wall_time=0.0,
        )


class RaisingSolver(Solver):
    """Raises ``exc`` from every solve."""

    name = "test_raising"

    def __init__(self, exc: BaseException):
        self.exc = exc

    def solve(self, problem, warm_start, rng):
        raise self.exc


class PerUAVSolver(Solver):
    """APCMPIO, except: raises for UAV 0, NaN controls for UAV 1 (by the problem's tag)."""

    name = "test_per_uav"

    def __init__(self):
        self.inner = make_solver("apcmpio")

    def solve(self, problem, warm_start, rng):
        uav = problem.tag[0]
        if uav == 0:
            raise ValueError("singular matrix\nin the plugin")
        if uav == 1:
            return NaNSolver().solve(problem, warm_start, rng)
        return self.inner.solve(problem, warm_start, rng)


# --- helpers --------------------------------------------------------------------------------


def controller(sc, solver, *, i=0, obstacles=None, settings=None, hook=None) -> UAVController:
    return UAVController(
        uav_id=i,
        model=sc.model,
        obstacles=sc.obstacles if obstacles is None else obstacles,
        settings=settings or sc.mpc,
        solver=solver,
        dt=sc.dt,
        seed=sc.seed,
        problem_hook=hook,
    )


def references(sc, n_steps=4):
    """Leader (T, 6) and the slots of every UAV (T, n, 4) of the paper run."""
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    leader = sc.leader.states(n_steps + hmax + 1)
    offsets = sc.formation.offsets_over(sc.dt * np.arange(len(leader)))
    return leader, desired_states(leader, offsets), hmax


def straight_reference(x0, hmax, speed=10.0):
    """Desired x, y, z, psi straight ahead (+y, psi = 0) from the state's position."""
    s = np.arange(hmax + 1) * speed * 0.5
    return np.column_stack(
        [np.full(hmax + 1, x0[0]), x0[1] + s, np.full(hmax + 1, x0[4]), np.zeros(hmax + 1)]
    )


def assert_safe(rec, model, x0, dt):
    """A finite control inside the admissible box, within every Table 5 row when applied;
    a finite plan and broadcast trajectory."""
    lo, hi = model.admissible_box(x0, dt)
    u = rec.control
    assert u.shape == (model.n_u,) and np.all(np.isfinite(u))
    assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9), (u, lo, hi)
    x1 = model.step_batch(x0, u, dt)
    assert np.all(model.step_rows(x0, x1, u, dt) <= 1e-9)  # eq. 5 rows (Table 5)
    assert np.all(np.isfinite(rec.plan)) and np.all(np.isfinite(rec.trajectory))
    assert math.isfinite(rec.cost) and math.isfinite(rec.violation)


#: a sphere of radius 30 m centred at (0, 60, 10); a UAV at (0, 29, 10) flying +y at 10 m/s is
#: 1 m from its surface (inside the R^p = 2 m protection zone) and heading into it
SPHERE = Sphere(name="ball", x=0.0, y=60.0, z=10.0, radius=30.0)
IN_ZONE = np.array([0.0, 29.0, 10.0, 0.0, 10.0, 0.0])
DEEP = np.array([0.0, 50.0, 10.0, 0.0, 10.0, 0.0])  # 20 m inside the sphere
#: obstacles 10 km away (culled from every problem): with them every test uses the paper's
#: obstacle kinds, so the compiled kernels are built once per session
FAR = (
    Cylinder(name="far cylinder", x=1e4, y=0.0, radius=10.0, height=10.0),
    Hemisphere(name="far hemisphere", x=-1e4, y=0.0, z=0.0, radius=10.0),
    Sphere(name="far sphere", x=0.0, y=-1e4, z=0.0, radius=10.0),
)


def world(*obstacles):
    return [*obstacles, *FAR]


# --- NaN warm start / previous plan ---------------------------------------------------------


def test_nan_previous_plan_is_dropped_for_the_hold_plan(paper, model):
    """A corrupted previous plan (NaN) is treated as no plan: the warm start the solver sees
    is the hold-the-state plan, and the answer is that of a freshly reset controller."""
    sc = paper
    leader, des, hmax = references(sc)
    x0 = sc.initial_states[2]
    seen = []
    ctrl = controller(sc, make_solver("apcmpio"), i=2, hook=lambda p, m: seen.append(m))
    ctrl.step(0, x0, des[: hmax + 1, 2])
    ctrl._prev_plan = np.full_like(ctrl._prev_plan, np.nan)
    seen.clear()
    rec = ctrl.step(1, x0, des[1 : hmax + 2, 2])
    assert_safe(rec, model, x0, sc.dt)
    hold = np.tile(model.hold_control(x0), (sc.mpc.control_horizon, 1))
    np.testing.assert_array_equal(seen[0]["warm_start"], hold)
    fresh = controller(sc, make_solver("apcmpio"), i=2)
    ref = fresh.step(1, x0, des[1 : hmax + 2, 2])
    np.testing.assert_array_equal(rec.control, ref.control)
    assert (rec.status, rec.fallback) == (ref.status, ref.fallback)


@pytest.mark.parametrize("solver_name", ["apcmpio", "pso", "ipopt"])
def test_solver_given_a_nan_initial_guess(paper, solver_name):
    """acados-style: a NaN initial guess handed straight to a solver is ignored (the same
    answer as no guess), and the answer is finite."""
    sc = paper
    _, des, hmax = references(sc)
    problems = []
    ctrl = controller(sc, make_solver(solver_name), i=2, hook=lambda p, m: problems.append(p))
    ctrl.step(0, sc.initial_states[2], des[: hmax + 1, 2])
    problem = problems[0]
    solver = make_solver(solver_name)
    nan_guess = np.full((problem.control_horizon, problem.n_u), np.nan)
    a = solver.solve(problem, nan_guess, np.random.default_rng(5))
    b = make_solver(solver_name).solve(problem, None, np.random.default_rng(5))
    assert np.all(np.isfinite(a.U)) and np.isfinite(a.fun) and np.isfinite(a.violation)
    np.testing.assert_allclose(a.U, b.U, rtol=1e-9, atol=1e-9)
    ev = problem.evaluate(a.U)  # the reported figures are the shared definition's
    assert (a.fun, a.violation, a.feasible) == pytest.approx((ev.cost, ev.violation, ev.feasible))


# --- plugins returning NaN or raising ----------------------------------------------------------


def test_plugin_returning_nan_falls_back_to_the_shifted_plan(paper, model, caplog):
    sc = paper
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])  # no obstacle anywhere near
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    ctrl = controller(sc, NaNSolver(), obstacles=world())
    with caplog.at_level(logging.WARNING, logger="swarmpc.framework.control.uav_controller"):
        rec = ctrl.step(0, x0, straight_reference(x0, hmax))
    assert_safe(rec, model, x0, sc.dt)
    # no previous plan: the warm start is the hold plan, feasible in free space
    assert (rec.status, rec.fallback, rec.feasible) == (
        "recovered:non_finite_controls",
        "shifted_plan",
        True,
    )
    np.testing.assert_allclose(rec.control, model.hold_control(x0))
    assert [r.status for r in rec.results] == ["non_finite_controls"] * 2  # xy and z
    assert "NaN or inf" in caplog.text
    x1 = model.step_batch(x0, rec.control, sc.dt)
    rec1 = ctrl.step(1, x1, straight_reference(x1, hmax))  # next step: the plan shifted
    assert_safe(rec1, model, x1, sc.dt)
    np.testing.assert_allclose(rec1.plan, np.vstack([rec.plan[1:], rec.plan[-1:]]))


class BadResultSolver(Solver):
    """Returns ``make(problem)`` instead of a proper result."""

    name = "test_bad_result"

    def __init__(self, make):
        self.make = make

    def solve(self, problem, warm_start, rng):
        return self.make(problem)


def _nan_result_with(U):
    return lambda problem: dataclasses.replace(NaNSolver().solve(problem, None, None), U=U(problem))


@pytest.mark.parametrize(
    ("make", "status"),
    [
        (
            _nan_result_with(lambda p: np.full((p.control_horizon, p.n_u), np.inf)),
            "non_finite_controls",
        ),
        (_nan_result_with(lambda p: np.zeros((p.control_horizon + 1, p.n_u))), "invalid_result"),
        (_nan_result_with(lambda p: [["fast"] * p.n_u] * p.control_horizon), "invalid_result"),
        (lambda p: None, "invalid_result"),
    ],
    ids=["inf", "wrong_shape", "strings", "none"],
)
def test_plugin_returning_garbage_is_recorded(paper, model, make, status):
    sc = paper
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    rec = controller(sc, BadResultSolver(make), obstacles=world()).step(
        0, x0, straight_reference(x0, hmax)
    )
    assert_safe(rec, model, x0, sc.dt)
    assert (rec.status, rec.fallback) == (f"recovered:{status}", "shifted_plan")


def test_plugin_raising_is_caught_logged_and_recorded(paper, model, caplog):
    sc = paper
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    ctrl = controller(sc, RaisingSolver(RuntimeError("factorisation failed")), obstacles=world())
    with caplog.at_level(logging.WARNING, logger="swarmpc.framework.control.uav_controller"):
        rec = ctrl.step(0, x0, straight_reference(x0, hmax))
    assert_safe(rec, model, x0, sc.dt)
    assert (rec.status, rec.fallback) == ("recovered:error:RuntimeError", "shifted_plan")
    assert "raised RuntimeError: factorisation failed" in caplog.text
    assert all(r.message == "factorisation failed" for r in rec.results)


@pytest.mark.parametrize(
    "exc",
    [
        ConfigurationError("must be > 0", "solver.options.tol"),
        MissingDependencyError("casadi is not installed"),
        KeyboardInterrupt(),
    ],
    ids=["configuration", "missing_dependency", "interrupt"],
)
def test_user_and_installation_errors_from_a_plugin_propagate(paper, exc):
    """Not solver failures: a run must stop with the message (CLI exit 2 / 3 / 130)."""
    sc = paper
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    ctrl = controller(sc, RaisingSolver(exc), obstacles=world())
    with pytest.raises(type(exc)):
        ctrl.step(0, x0, straight_reference(x0, hmax))


def test_swarm_controller_with_a_nan_plugin_keeps_every_uav_finite(paper, model):
    sc = paper
    leader, des, hmax = references(sc)
    swarm = SwarmController(
        model=model, obstacles=sc.obstacles, settings=sc.mpc, solver=NaNSolver(), dt=sc.dt
    )
    x = sc.initial_states.copy()
    for k in range(2):
        recs = swarm.step(k, x, np.transpose(des[k : k + hmax + 1], (1, 0, 2)), leader[k])
        for i, rec in enumerate(recs):
            assert_safe(rec, model, x[i], sc.dt)
            assert rec.status.endswith("non_finite_controls") and rec.fallback is not None
        x = model.step_batch(x, np.array([r.control for r in recs]), sc.dt)
    assert np.all(np.isfinite(x))


class PretendXYFails(Solver):
    """APCMPIO whose xy answers are reported as failed with the given fallback."""

    name = "test_pretend"

    def __init__(self, fallback: str):
        self.inner = make_solver("apcmpio")
        self.fallback = fallback

    def solve(self, problem, warm_start, rng):
        res = self.inner.solve(problem, warm_start, rng)
        if problem.tag[1] != "xy":
            return res
        return dataclasses.replace(res, success=False, status="pretend", fallback=self.fallback)


@pytest.mark.parametrize(
    ("fallback", "recorded"), [("least_violation", None), ("first_feasible", "first_feasible")]
)
def test_recovered_plan_records_only_the_fallback_that_survived(paper, model, fallback, recorded):
    """The z subproblem repairs a failed xy answer: the status says so, and a subproblem's
    "least_violation" is not reported for a feasible final plan (its "first_feasible" is)."""
    sc = paper
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    rec = controller(sc, PretendXYFails(fallback), obstacles=world()).step(
        0, x0, straight_reference(x0, hmax)
    )
    assert_safe(rec, model, x0, sc.dt)
    assert (rec.status, rec.fallback, rec.feasible) == ("recovered:pretend", recorded, True)


# --- no feasible candidate ---------------------------------------------------------------------


@pytest.mark.parametrize("rule", ["strict", "no_growth"])
def test_start_inside_the_protection_zone_heading_in(paper, model, rule):
    """1 m from the sphere at 10 m/s towards it: no plan keeps the clearance (strict: R^p;
    no_growth: the current 1 m), the least violating one is applied (the fallback chain with
    the paper's rows: clearance at the samples of N_p, no safety layer)."""
    sc = paper
    settings = dataclasses.replace(
        sc.mpc, intrusion_rule=rule, safety_horizon=0, clearance_substeps=0, safety_layer="off"
    )
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    ctrl = controller(sc, make_solver("apcmpio"), obstacles=world(SPHERE), settings=settings)
    rec = ctrl.step(0, IN_ZONE, straight_reference(IN_ZONE, hmax))
    assert_safe(rec, model, IN_ZONE, sc.dt)
    assert (rec.status, rec.fallback, rec.feasible) == (
        "no_feasible_candidate",
        "least_violation",
        False,
    )
    assert rec.violation > 0
    # it turns away and slows down: the least violating plan does not fly straight on
    assert rec.control[0] < IN_ZONE[2] and rec.control[1] != 0.0
    # with the safety layer (the defaults) the step is reported uncertified, still inside
    # the eq. 5 box
    layered = dataclasses.replace(sc.mpc, intrusion_rule=rule)
    ctrl = controller(sc, make_solver("apcmpio"), obstacles=world(SPHERE), settings=layered)
    rec = ctrl.step(0, IN_ZONE, straight_reference(IN_ZONE, hmax))
    assert_safe(rec, model, IN_ZONE, sc.dt)
    assert rec.safety == "uncertified" and not rec.feasible


def test_start_deep_inside_an_obstacle_strict(paper, model):
    sc = paper
    settings = dataclasses.replace(sc.mpc, intrusion_rule="strict")
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    for solver in (make_solver("apcmpio"), NaNSolver()):
        ctrl = controller(sc, solver, obstacles=world(SPHERE), settings=settings)
        rec = ctrl.step(0, DEEP, straight_reference(DEEP, hmax))
        assert_safe(rec, model, DEEP, sc.dt)
        assert not rec.feasible and rec.violation > 0
        assert rec.status in ("no_feasible_candidate", "non_finite_controls")
        assert rec.fallback in ("least_violation", "shifted_plan", "hold", "brake")


@pytest.mark.parametrize("climb", [2.0, 4.0, -3.0])
def test_brake_fallback_slows_down_and_levels_off(paper, model, climb):
    """NaN plugin in the protection zone, climbing or sinking: the braking plan is the least
    violating candidate; its first command is the slowest admissible speed, the current yaw
    and the vertical speed closest to zero that the rate limit allows (the fallback chain
    alone with the paper's rows: the safety layer off, clearance at the samples of N_p)."""
    sc = paper
    x0 = IN_ZONE.copy()
    x0[5] = climb
    settings = dataclasses.replace(
        sc.mpc,
        intrusion_rule="strict",
        safety_layer="off",
        safety_horizon=0,
        clearance_substeps=0,
    )
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    ctrl = controller(sc, NaNSolver(), obstacles=world(SPHERE), settings=settings)
    rec = ctrl.step(0, x0, straight_reference(x0, hmax))
    assert_safe(rec, model, x0, sc.dt)
    assert (rec.status, rec.fallback) == ("non_finite_controls", "brake")
    lo, _ = model.admissible_box(x0, sc.dt)
    assert rec.control[0] == pytest.approx(lo[0])  # slowest admissible speed: 10 - 4 m/s
    assert rec.control[0] == pytest.approx(x0[2] - model.beta_v * model.dv_max)
    assert rec.control[1] == pytest.approx(x0[3])  # current yaw
    lam1 = model.step_batch(x0, rec.control, sc.dt)[5]
    max_change = model.dlambda_max * sc.dt  # |d lambda / dt| <= 4 m/s^2 (Table 5)
    expected = math.copysign(max(abs(climb) - max_change, 0.0), climb)
    assert lam1 == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("rule", ["strict", "no_growth"])
def test_two_uavs_starting_too_close(paper, model, rule):
    """1 m apart (< 2 R^p = 4 m), side by side: the higher-priority UAV flies its own plan;
    the lower one cannot reach 4 m by the first constrained sample under the strict rule
    (least violation), and keeps the separation from shrinking under no_growth."""
    sc = paper
    settings = dataclasses.replace(sc.mpc, intrusion_rule=rule)
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    swarm = SwarmController(
        model=model, obstacles=world(), settings=settings, solver=make_solver("apcmpio"), dt=sc.dt
    )
    x = np.array([[0.0, 0.0, 10.0, 0.0, 10.0, 0.0], [1.0, 0.0, 10.0, 0.0, 10.0, 0.0]])
    ref = np.stack([straight_reference(x[0], hmax), straight_reference(x[1], hmax)])
    ref[0, :, 0] -= 5.0  # slots 10 m apart
    ref[1, :, 0] += 5.0
    recs = swarm.step(0, x, ref, x[0])
    for i, rec in enumerate(recs):
        assert_safe(rec, model, x[i], sc.dt)
    high, low = sorted(recs, key=lambda r: r.priority)
    assert (high.status, high.fallback) == ("ok", None)
    if rule == "strict":
        assert (low.status, low.fallback, low.feasible) == (
            "no_feasible_candidate",
            "least_violation",
            False,
        )
    else:
        assert (low.status, low.fallback, low.feasible) == ("ok", None, True)
        d = np.linalg.norm(high.trajectory[:, POS] - low.trajectory[:, POS], axis=1)
        assert np.all(d >= 1.0 - 1e-6)  # an existing intrusion may not grow
    d_end = np.linalg.norm(high.trajectory[-1, POS] - low.trajectory[-1, POS])
    assert d_end > 2.0  # they plan to move apart


# --- IPOPT failure statuses ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "status"),
    [
        ({"max_iter": 1}, "Maximum_Iterations_Exceeded"),
        ({"max_iter": 1, "retry_cold": False}, "Maximum_Iterations_Exceeded"),
        ({"max_wall_time": 1e-6}, "Maximum_WallTime_Exceeded"),
    ],
)
def test_ipopt_failure_status_is_recorded_and_a_fallback_used(paper, model, options, status):
    pytest.importorskip("casadi")
    from swarmpc.solvers.ipopt import IpoptSolver

    sc = paper
    _, des, hmax = references(sc)
    x0 = sc.initial_states[2]
    rec = controller(sc, IpoptSolver(**options), i=2).step(0, x0, des[: hmax + 1, 2])
    assert_safe(rec, model, x0, sc.dt)
    assert [r.status for r in rec.results] == [status]  # IPOPT is solved coupled
    assert not rec.results[0].success
    assert rec.status in (f"recovered:{status}", status)
    # the unconverged point, the warm start, or the least violating of them: never "None"
    assert rec.fallback in ("last_iterate", "warm_start", "least_violation")


# --- stale neighbour data ---------------------------------------------------------------------


def _neighbour_case(sc):
    """UAV 3 of the paper behind UAV 2's (higher-priority) plan, 4 m ahead of it."""
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    ahead = np.column_stack(
        [np.zeros(12), 4.0 + 5.0 * np.arange(-2, 10), np.full(12, 10.0)]
    )  # 12 positions from sample k - 2 on, flying +y at 10 m/s
    return x0, straight_reference(x0, hmax), ahead


def test_stale_neighbour_plan_is_advanced_to_the_current_sample(paper, model):
    sc = paper
    x0, ref, ahead = _neighbour_case(sc)
    k = 7
    stale = NeighbourPlan(uav_id=1, positions=ahead, priority=1, k=k - 2)
    fresh = NeighbourPlan(uav_id=1, positions=ahead[2:], priority=1, k=None)
    a = controller(sc, make_solver("apcmpio"), i=2, obstacles=world()).step(
        k, x0, ref, [stale], priority=2
    )
    b = controller(sc, make_solver("apcmpio"), i=2, obstacles=world()).step(
        k, x0, ref, [fresh], priority=2
    )
    assert_safe(a, model, x0, sc.dt)
    np.testing.assert_array_equal(a.control, b.control)
    assert (a.status, a.fallback) == (b.status, b.fallback)
    # a stale plan that still covers the horizon keeps the separation
    n = min(len(a.trajectory), len(ahead) - 2)
    d = np.linalg.norm(a.trajectory[:n, POS] - ahead[2 : 2 + n], axis=1)
    assert np.all(d[2:] >= 2 * sc.mpc.protection_radius - 1e-6)


def test_neighbour_plan_too_old_is_a_clear_error(paper):
    sc = paper
    x0, ref, ahead = _neighbour_case(sc)
    ctrl = controller(sc, make_solver("apcmpio"), i=2, obstacles=world())
    old = NeighbourPlan(uav_id=1, positions=ahead, priority=1, k=0)
    with pytest.raises(ConfigurationError) as info:
        ctrl.step(len(ahead), x0, ref, [old], priority=2)
    assert info.value.path == "neighbours[0].k"
    assert "does not cover the current sample" in str(info.value)
    assert ctrl._prev_plan is None  # nothing was flown


# --- recorded in the results -------------------------------------------------------------------


def test_failures_reach_run_result_csv_and_summary(paper, tmp_path):
    sc = paper
    run = simulate(sc, solver=PerUAVSolver())
    K, n = run.steps_done, sc.n_uav
    assert K == 2
    assert np.all(np.isfinite(run.states)) and np.all(np.isfinite(run.controls))
    lo, hi = sc.model.admissible_box(run.states[:K], sc.dt)
    assert np.all(run.controls >= lo - 1e-9) and np.all(run.controls <= hi + 1e-9)
    for k in range(K):
        assert run.status[k][0].endswith("error:ValueError")
        assert run.status[k][1].endswith("non_finite_controls")
        assert run.fallback[k][0] is not None and run.fallback[k][1] is not None
    out = write_results(run, tmp_path / "run")
    with open(out / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == (K + 1) * n
    numeric = [c for c in rows[0] if c not in ("uav", "solver", "status", "safety")]
    for row in rows[: K * n]:  # the last sample has no control: blank cells
        assert all(math.isfinite(float(row[c])) for c in numeric), row
        k, i = round(float(row["t"]) / sc.dt), sc.uav_names.index(row["uav"])
        fb = run.fallback[k][i]
        assert row["status"] == (run.status[k][i] if fb is None else f"{run.status[k][i]}:{fb}")
    summary = json.loads((out / "summary.json").read_text())
    statuses = collections.Counter(s for row in run.status for s in row)
    fallbacks = collections.Counter(f for row in run.fallback for f in row if f is not None)
    assert summary["status_counts"] == dict(statuses)
    assert summary["fallback_counts"] == dict(fallbacks)
    assert sum(summary["status_counts"].values()) == K * n
    failed = sum(v for s, v in summary["status_counts"].items() if "error:ValueError" in s)
    assert failed == K  # UAV 0 at both steps


def test_a_run_with_a_raising_plugin_completes(paper, tmp_path):
    sc = paper
    run = simulate(sc, solver=RaisingSolver(RuntimeError("boom")))
    assert run.steps_done == sc.n_steps and not run.interrupted
    assert np.all(np.isfinite(run.states))
    assert all("error:RuntimeError" in s for row in run.status for s in row)
    summary = json.loads((write_results(run, tmp_path) / "summary.json").read_text())
    assert sum(v for s, v in summary["status_counts"].items() if "error:RuntimeError" in s) == (
        sc.n_steps * sc.n_uav
    )
    assert summary["table5_violations"]["total"] == 0

"""The motion-model seam: the framework reads a state only through the model's hooks, so a
model with another state layout (the shipped point mass, a 4-state plugin whose velocity is
not a state) flies, is certified, plotted and written like the paper's."""

from __future__ import annotations

import csv
import dataclasses
import logging
import math

import numpy as np
import plugin_fixtures as pf
import pytest
from course_helpers import WINDOW_WALL, course, scenario_from_dict

from swarmpc.framework.analysis.figures import draw_figures, load_result
from swarmpc.framework.analysis.results import trajectory_columns, write_results
from swarmpc.framework.analysis.verify import verify_result
from swarmpc.framework.control.simulator import make_solver, simulate
from swarmpc.framework.control.uav_controller import (
    UAVController,
    max_step_displacement,
    reference_rows,
)
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import dump_scenario, load_scenario
from swarmpc.models.double_integrator import DoubleIntegratorModel
from swarmpc.models.semi_decoupled import SemiDecoupledModel
from swarmpc.solvers.pio_family import APCMPIO


def test_the_paper_models_kinematic_state_is_its_own_state():
    """Obstacles read ``[x, y, v_h, psi, z, v_z]``: for eq. 3 that is the state, bit for bit
    (psi unwrapped), so the paper's activations are unchanged."""
    m = SemiDecoupledModel()
    x = np.array([3.0, -4.0, 11.0, 7.5, 20.0, -1.5])  # psi beyond 2 pi stays as it is
    assert np.array_equal(m.kinematic_state(x), x)
    pos, vel = m.kinematics(x)
    assert np.array_equal(pos, [3.0, -4.0, 20.0])
    assert np.allclose(vel, [11.0 * math.sin(7.5), 11.0 * math.cos(7.5), -1.5], rtol=0, atol=1e-12)
    assert m.max_speed() == pytest.approx(math.hypot(15.0, 5.0))


def test_the_point_mass_hooks_against_independent_formulas():
    m = DoubleIntegratorModel()
    x = np.array([1.0, 2.0, 3.0, -6.0, 8.0, 1.5])
    assert np.allclose(m.kinematic_state(x), [1.0, 2.0, 10.0, math.atan2(-6.0, 8.0), 3.0, 1.5])
    # the inverse used for a scenario's [[uavs]] rows
    back = m.state_from_kinematics(np.array([1.0, 2.0, 3.0]), 10.0, math.atan2(-6.0, 8.0), 1.5)
    assert np.allclose(back, x)
    # forward Euler of p'' = a over tau = 0.5 s: the position moves with v(k), so the path
    # between samples is the straight segment the continuous checks certify
    u = np.array([1.0, -2.0, 0.5])
    xn = m.step_batch(x, u, 0.5)
    assert np.allclose(xn[:3], x[:3] + 0.5 * x[3:])
    assert np.allclose(xn[3:], x[3:] + 0.5 * u)
    # braking: the decelerating command at the bounds, as the safety continuation uses it
    lo, hi = m.admissible_box(x, 0.5)
    assert np.allclose(m.brake_control(x, lo, hi, 0.5), [4.0, -4.0, -3.0])


def test_a_model_without_a_speed_bound_culls_nothing():
    """Culling uses the model's max_speed; a plugin that declares none gets no culling (the
    old rule assumed the paper's 15 m/s for every model: a faster model lost its obstacles)."""
    assert max_step_displacement(pf.IntegratorModel(), 0.5) == math.inf
    assert max_step_displacement(DoubleIntegratorModel(v_max=30.0, vz_max=0.5), 0.5) == (
        pytest.approx(0.5 * math.sqrt(30.0**2 + 30.0**2 + 0.5**2))
    )


def test_initial_speeds_are_checked_against_the_models_bounds():
    di = {"kind": "double_integrator", "v_max_mps": 12.0}
    with pytest.raises(ConfigurationError) as err:
        course([], model=di, v=13.0)
    assert str(err.value) == (
        "uavs[0].v_mps: must be inside the model's speed bounds [0, 12] m/s, got 13.0"
    )
    with pytest.raises(ConfigurationError, match=r"model\.a_max_mps2: must be > 0"):
        course([], model={"kind": "double_integrator", "a_max_mps2": 0.0})
    with pytest.raises(ConfigurationError, match=r"model\.v_max: unknown key.*'v_max_mps'"):
        course([], model={"kind": "double_integrator", "v_max": 12.0})


def test_a_point_mass_scenario_round_trips_through_its_file(tmp_path):
    sc = course([], model={"kind": "double_integrator"}, n=2, v=9.0)
    assert np.allclose(sc.initial_states[0], [-5.0, 0.0, 12.0, 0.0, 9.0, 0.0])
    path = tmp_path / "di.toml"
    path.write_text(dump_scenario(sc), encoding="utf-8")
    again = load_scenario(str(path))
    assert again.model == sc.model
    assert np.array_equal(again.initial_states, sc.initial_states)


def test_a_model_whose_velocity_is_not_a_state_flies_next_to_every_obstacle_kind():
    """The 4-state integrator of the plugin fixtures (x, y, z, psi; velocity = control) next
    to a sphere, a cylinder, a hemisphere, a yawed box and a wall with an opening: the
    activations read its kinematic state and the controller applies finite controls in its
    box (``Sphere.activation`` used to unpack the state as eq. 3's six components)."""
    obstacles = [
        {"kind": "sphere", "x_m": 12.0, "y_m": 30.0, "z_m": 12.0, "radius_m": 5.0},
        {"kind": "cylinder", "x_m": -12.0, "y_m": 25.0, "radius_m": 4.0, "height_m": 30.0},
        {"kind": "hemisphere", "x_m": 0.0, "y_m": 70.0, "z_m": 0.0, "radius_m": 6.0},
        {
            "kind": "box",
            "x_m": 15.0,
            "y_m": 10.0,
            "half_width_x_m": 3.0,
            "half_width_y_m": 2.0,
            "z_max_m": 30.0,
            "yaw_deg": 30.0,
        },
        {**WINDOW_WALL, "y0_m": 40.0, "y1_m": 40.0},
    ]
    sc = course(obstacles, n=1, duration=3.0, v=6.0)
    model = pf.IntegratorModel(u_max=4.0)
    x0 = np.array([model.state_from_kinematics(np.array([0.0, 0.0, 12.0]), 6.0, 0.0, 0.0)])
    sc = dataclasses.replace(sc, model=model, initial_states=x0)
    run = simulate(sc)
    U = run.controls[: run.steps_done]
    assert U.shape == (6, 1, 4) and np.all(np.isfinite(U))
    assert np.all(np.abs(U) <= 4.0 + 1e-9)
    assert np.all(np.isfinite(run.states))
    assert run.states[-1, 0, 1] > 5.0  # it moved along the course


def test_the_priority_claim_reads_the_leader_in_its_own_layout_for_any_model():
    sc = course([], duration=2.0)
    model = pf.IntegratorModel()
    ctrl = UAVController(
        uav_id=0, model=model, obstacles=(), settings=sc.mpc, solver=APCMPIO(), dt=0.5
    )
    leader = np.array([3.0, 4.0, 10.0, 0.0, 12.0, 0.0])  # [x, y, v, psi, z, lambda]
    x = np.array([0.0, 0.0, 12.0, 0.0])
    ref = np.zeros((ctrl.max_horizon + 1, 4))
    claim = ctrl.priority_claim(x, ref, leader)
    assert claim.dist_leader == pytest.approx(5.0)


def test_a_point_mass_flies_the_thin_wall_window_and_is_certified(tmp_path):
    """The paper's controller, safety layer, verify and figures with a second state layout:
    a point mass at 12 m/s through a 7 m window of a 0.3 m wall, every step clear."""
    di = {"kind": "double_integrator"}
    sc = course([WINDOW_WALL], n=1, duration=12.0, model=di, workspace={"z_min_m": 0.0})
    run = simulate(sc)
    out = tmp_path / "di"
    write_results(run, out)
    draw_figures(out)
    cert = verify_result(out)
    assert cert.passed, cert.text()
    assert run.states[-1, 0, 1] > 110.0  # through the window
    with (out / "trajectory.csv").open(newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header) == trajectory_columns(sc.model)
    assert header[2:11] == ["x", "y", "z", "vx", "vy", "vz", "ax_cmd", "ay_cmd", "az_cmd"]
    # the state figures draw the horizontal speed, heading and climb rate of the point mass
    res = load_result(out)
    tr = res.uavs[0]
    assert np.allclose(tr["v"], np.hypot(tr["vx"], tr["vy"]))
    assert np.allclose(tr["lambda"], tr["vz"])
    assert res.scenario.limits.v_max == 15.0 and math.isnan(res.scenario.limits.dv_max)
    assert (out / "figures" / "states.png").is_file()


#: a point mass 40 m behind its slot at 8 m/s, the leader at 12 m/s along +Y: it wants to
#: accelerate beyond a_max
BEHIND = {
    "scenario": {"name": "behind", "duration_s": 1.0, "dt_s": 0.5, "seed": 0},
    "model": {"kind": "double_integrator"},
    "leader": {"x_m": 0.0, "y_m": 0.0, "z_m": 12.0, "v_mps": 12.0, "psi_deg": 0.0,
               "lambda_mps": 0.0, "segments": [{"t_start_s": 0.0, "t_end_s": 1.0,
               "v_mps": 12.0, "yaw_rate_degps": 0.0, "climb_rate_mps": 0.0}]},
    "uavs": [{"name": "U1", "x_m": 0.0, "y_m": -40.0, "z_m": 12.0, "v_mps": 8.0,
              "psi_deg": 0.0, "lambda_mps": 0.0}],
    "formation": [{"t_start_s": 0.0, "t_end_s": 1.0, "shape": "point",
                   "offsets_m": [[0.0, 0.0, 0.0]]}],
    "obstacles": [],
}  # fmt: skip


def test_ipopt_plans_the_point_mass_inside_its_acceleration_box():
    """IPOPT plans in physical units and sees only the rows, so the point mass's acceleration
    bounds are rows: the UAV of :data:`BEHIND` asks for more than a_max, and IPOPT's plan
    keeps |a| <= a_max per axis, so the control the controller applies (clipped into eq. 5's
    box) is the plan's first row. Without the rows IPOPT answered 14 m/s^2, the applied
    control was clipped, and on ``paper_double_integrator`` the UAVs left the certified path
    (1.07 m into mountain area 2)."""
    caught = []
    sc = scenario_from_dict(BEHIND)
    simulate(sc, solver_name="ipopt", problem_hook=lambda p, meta: caught.append((p, meta)))
    problem, meta = caught[0]
    assert meta["k"] == 0
    model = sc.model
    a_max = np.array([model.a_max, model.a_max, model.az_max])
    res = make_solver("ipopt", {}).solve(problem, meta["warm_start"], np.random.default_rng(0))
    assert res.feasible
    assert res.U[0, 1] > 0.9 * model.a_max  # it does want to accelerate hard
    assert np.all(np.abs(res.U) <= a_max + 1e-6), res.U
    lo, hi = model.admissible_box(problem.x0, sc.dt)
    np.testing.assert_allclose(np.clip(res.U[0], lo, hi), res.U[0], rtol=0, atol=1e-6)


def test_a_certified_plan_applied_clipped_is_warned(monkeypatch, caplog):
    """The controller's net under the contract: where a model's rows do not hold its box, a
    certified plan can lie outside it, and the step that applies it clipped says so (here the
    box the controller clips into is narrowed to 1 m/s^2 under IPOPT's plan)."""
    sc = scenario_from_dict(BEHIND)
    narrow = (-np.ones(3), np.ones(3))
    monkeypatch.setattr(DoubleIntegratorModel, "admissible_box", lambda self, x, dt: narrow)
    ctrl = UAVController(
        uav_id=0,
        model=sc.model,
        obstacles=sc.obstacles,
        settings=sc.mpc,
        solver=make_solver("ipopt", {}),
        dt=sc.dt,
        seed=0,
    )
    x0 = sc.model.state_from_kinematics(np.array([0.0, -40.0, 12.0]), 8.0, 0.0, 0.0)
    ref = np.zeros((reference_rows(sc.mpc, sc.model, sc.dt), 4))
    ref[:, 1] = 6.0 * np.arange(len(ref))  # the slot at 12 m/s along +Y
    ref[:, 2] = 12.0
    with caplog.at_level(logging.WARNING, logger="swarmpc.framework.control.uav_controller"):
        rec = ctrl.step(0, x0, ref)
    assert rec.feasible and rec.plan[0, 1] > 1.5
    assert rec.control[1] == 1.0
    assert "applied clipped, off the certified path" in caplog.text


def test_the_rate_figures_draw_the_models_declared_rate_limits():
    """The figures' bounds come from the model's hooks: Table 5's rates for eq. 3, nothing
    (NaN) for a model that declares none; the contract rejects a malformed declaration."""
    from swarmpc.framework.analysis.figures import _limits
    from swarmpc.framework.plugins.contracts import ContractError, check_model

    paper = _limits(SemiDecoupledModel())
    assert (paper.dv_max, paper.dlambda_max) == (4.0, 4.0)  # Table 5
    assert paper.dpsi_max == pytest.approx(math.radians(10.0))
    di = _limits(DoubleIntegratorModel())
    assert all(math.isnan(r) for r in (di.dv_max, di.dpsi_max, di.dlambda_max))

    class BadRates(DoubleIntegratorModel):
        name = "bad_rates"

        def rate_limits(self):
            return (1.0, -2.0)

    with pytest.raises(ContractError, match="rate_limits"):
        check_model(BadRates(), fly=True)

"""Safety on courses nobody tuned for (docs/safety.md): continuous clearance rows, the safety
horizon, the safety layer and the workspace, each with the course that used to fail."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from course_helpers import WINDOW_WALL, course

from swarmpc.framework.analysis.metrics import safety_layer_counts
from swarmpc.framework.analysis.results import write_results
from swarmpc.framework.analysis.verify import verify_result
from swarmpc.framework.control.exchange import NeighbourPlan
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.control.uav_controller import UAVController
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.mission.workspace import Workspace
from swarmpc.obstacles.box import Box
from swarmpc.solvers.pio_family import APCMPIO


def thin_wall(y, *, thickness=0.4, height=40.0, width=200.0):
    return {
        "kind": "box",
        "name": "thin wall",
        "x_m": 0.0,
        "y_m": y,
        "half_width_x_m": width / 2,
        "half_width_y_m": thickness / 2,
        "z_max_m": height,
    }


def certify(sc, tmp_path, solver="apcmpio"):
    run = simulate(sc, solver_name=solver)
    write_results(run, tmp_path / solver)
    return run, verify_result(tmp_path / solver)


def single_uav_problem(sc, state, settings=None):
    """The coupled MPC problem of UAV 0 at k = 0 (recorded through the problem hook)."""
    seen = []
    ctrl = UAVController(
        uav_id=0,
        model=sc.model,
        obstacles=sc.obstacles,
        settings=settings or sc.mpc,
        solver=APCMPIO(),
        dt=sc.dt,
        problem_hook=lambda p, meta: seen.append(p),
        workspace=sc.workspace,
    )
    ctrl.settings = dataclasses.replace(ctrl.settings, decoupling="coupled")
    ctrl.decoupling = "coupled"
    hmax = ctrl.max_horizon
    ref = np.array([[state[0], state[1] + 7.5 * s, state[4], 0.0] for s in range(hmax + 1)])
    rec = ctrl.step(0, state, ref)
    return seen[0], rec


# --- a thin wall between two samples ---------------------------------------------------------


def test_a_step_through_a_thin_wall_breaks_the_rows_although_both_samples_are_clear():
    """15 m/s = 7.5 m per sample; the 0.4 m wall lies between samples 2 and 3, each 3.55 m
    from it. Sample-only clearance would accept flying straight on; the rows along each
    step do not (the motion between two samples is the straight segment, eq. 3)."""
    sc = course([thin_wall(18.75)], n=1)
    x0 = np.array([0.0, 0.0, 15.0, 0.0, 12.0, 0.0])
    problem, rec = single_uav_problem(sc, x0)
    straight = problem.hold_plan()
    ev = problem.evaluate(straight)
    pos = ev.trajectory[:, [0, 1, 4]]
    wall = sc.obstacles[0]
    assert np.all(wall.signed_distance(pos) > sc.mpc.protection_radius)  # every sample clear
    assert not ev.feasible and ev.violation > 1.0  # but the segment 2 -> 3 goes through
    # 1.25 s before a 200 m wide, 40 m tall wall nothing can avoid it: the controller says
    # so instead of applying an uncertified plan silently
    assert rec.safety == "uncertified" and not rec.feasible


def test_thin_wall_with_a_window_is_flown_through_and_certified(tmp_path):
    """A 0.3 m thick, 40 m tall, 200 m wide wall with a 7 m x 7 m window 2 m off the path:
    at 14 m/s (7 m per sample) a step could jump the wall between two samples; the UAV flies
    through the window with every step clear (it used to cross walls between samples while
    ``summary.json`` said ``collisions: 0``)."""
    wall = WINDOW_WALL
    sc = course([wall], n=1, v=14.0, duration=12.0, workspace={"z_min_m": 0.0})
    run, cert = certify(sc, tmp_path)
    assert cert.passed, cert.text()
    assert run.states[-1, 0, 1] > 110.0  # through the window, on the far side
    assert cert.check("clearance_continuous").detail["ccd_collisions"] == 0


# --- the safety horizon ------------------------------------------------------------------------


def test_the_short_horizon_no_longer_hides_a_wall_three_seconds_away():
    """A wall 42 m ahead of a UAV at 15 m/s (2.8 s): with the paper's constraints on the short
    horizon only (N_p = 3, 1.5 s) flying straight on is 'feasible'; over the safety horizon
    it is not."""
    sc = course([thin_wall(44.0, thickness=2.0)], n=1)
    x0 = np.array([0.0, 0.0, 15.0, 0.0, 12.0, 0.0])
    paper = dataclasses.replace(sc.mpc, horizon_short=3, safety_horizon=0)
    p_paper, _ = single_uav_problem(sc, x0, paper)
    assert p_paper.horizon == 3 and p_paper.safety_horizon == 3
    assert p_paper.evaluate(p_paper.hold_plan()).feasible
    ours = dataclasses.replace(sc.mpc, horizon_short=3)
    p_ours, _ = single_uav_problem(sc, x0, ours)
    assert p_ours.horizon == 3 and p_ours.safety_horizon == ours.safety_steps(sc.dt) > 6
    assert not p_ours.evaluate(p_ours.hold_plan()).feasible


# --- moving obstacles --------------------------------------------------------------------------


def test_a_cell_drifting_towards_the_natural_bypass_side_is_passed(tmp_path):
    """An unlimited-height cell (r 10 m) starts 8 m left of the path 110 m ahead and drifts
    right at 3 m/s, towards the side a UAV would naturally bypass it on; and a sphere of
    radius 15 m comes head-on at 6 m/s."""
    obstacles = [
        {
            "kind": "cylinder",
            "name": "drifting cell",
            "x_m": -8.0,
            "y_m": 110.0,
            "radius_m": 10.0,
            "height_m": math.inf,
            "velocity_mps": [3.0, 0.0, 0.0],
        },
        {
            "kind": "sphere",
            "name": "head-on",
            "x_m": 5.0,
            "y_m": 260.0,
            "z_m": 12.0,
            "radius_m": 15.0,
            "velocity_mps": [0.0, -6.0, 0.0],
        },
    ]
    sc = course(obstacles, duration=20.0, workspace={"z_min_m": 0.0})
    _, cert = certify(sc, tmp_path)
    assert cert.passed, cert.text()


# --- the workspace -----------------------------------------------------------------------------


def test_a_ground_that_the_reference_passes_below(tmp_path):
    """The leader descends at 3 m/s from 12 m to -18 m; the ground z = 0 holds every UAV at
    z >= R^p."""
    sc = course([], duration=10.0, climb=-3.0, workspace={"z_min_m": 0.0})
    assert sc.workspace == Workspace(z_min=0.0)
    run, cert = certify(sc, tmp_path)
    assert cert.passed, cert.text()
    assert run.reference[-1, :, 2].max() < -10.0
    assert run.states[:, :, 4].min() >= sc.mpc.protection_radius - 1e-6


# --- the safety layer --------------------------------------------------------------------------


def test_safety_layer_replaces_an_uncertified_plan_by_a_certified_manoeuvre():
    """A plugin that returns a plan flying into a block 55 m ahead (4.6 s at 12 m/s, within
    the 5 s safety horizon): the layer applies a certified manoeuvre of the library and says
    which."""
    from swarmpc.framework.core.protocols import SolveResult

    class StraightOn:
        name = "straight_on"
        preferred_decoupling = "coupled"

        def solve(self, problem, warm_start, rng):
            U = problem.hold_plan()
            ev = problem.evaluate(U)
            return SolveResult(
                x=problem.free_part(U),
                U=U,
                fun=ev.cost,
                fun_xy=ev.cost_xy,
                fun_z=ev.cost_z,
                violation=ev.violation,
                feasible=ev.feasible,
                success=True,
                status="ok",
                message="",
                nit=0,
                nfev=1,
                wall_time=0.0,
                trajectory=ev.trajectory,
            )

    box = Box(name="block", x=0.0, y=60.0, half_width_x=30.0, half_width_y=5.0, z_max=25.0)
    sc = course([], n=1)
    ctrl = UAVController(
        uav_id=0, model=sc.model, obstacles=[box], settings=sc.mpc, solver=StraightOn(), dt=0.5
    )
    x0 = np.array([0.0, 0.0, 12.0, 0.0, 12.0, 0.0])
    ref = np.array([[0.0, 6.0 * s, 12.0, 0.0] for s in range(ctrl.max_horizon + 1)])
    rec = ctrl.step(0, x0, ref)
    assert rec.safety is not None and rec.safety.startswith("manoeuvre:")
    assert rec.feasible
    names = [n for n, _ in ctrl.manoeuvres(_full_problem(ctrl, x0, ref), 0)]
    # 3^3 box combinations and the model's brake plan (no certified plan yet to shift)
    assert len(names) == 28 and "v_cmd=min,psi_cmd=hold,z_cmd=max" in names
    assert names[-1] == "brake"
    off = dataclasses.replace(sc.mpc, safety_layer="off")
    ctrl_off = UAVController(
        uav_id=0, model=sc.model, obstacles=[box], settings=off, solver=StraightOn(), dt=0.5
    )
    assert ctrl_off.step(0, x0, ref).safety is None


@pytest.mark.parametrize("order", ["earliest", "obstacles_first"])
def test_the_hazard_order_applies_the_plan_whose_first_breach_comes_latest(order):
    """Of two plans that break hard rows, one entering the wall's clearance at step 14 and
    one closing on a neighbour at step 3: ``"earliest"`` (the default) ranks the wall plan
    first, it leaves 11 more samples to re-plan; ``"obstacles_first"`` the separation plan.
    A tie in the first breach goes to the plan that keeps the obstacle rows either way."""
    sc = course([thin_wall(150.0, thickness=2.0)], n=1)
    assert MPCSettings().hazard_order == "earliest"
    settings = dataclasses.replace(sc.mpc, hazard_order=order)
    seen = []
    ctrl = UAVController(
        uav_id=0,
        model=sc.model,
        obstacles=sc.obstacles,
        settings=settings,
        solver=APCMPIO(),
        dt=sc.dt,
        problem_hook=lambda p, meta: seen.append(p),
    )
    x0 = np.array([0.0, 0.0, 12.0, 0.0, 12.0, 0.0])
    ref = np.array([[0.0, 6.0 * s, 12.0, 0.0] for s in range(ctrl.max_horizon + 1)])
    beside = np.array([[5.0, 6.0 * s, 12.0] for s in range(ctrl.max_horizon + 19)])
    ctrl.step(0, x0, ref, [NeighbourPlan(1, beside, 1)], priority=2)
    p = seen[-1]
    assert p.hazard_order == order
    steps, groups = p.row_steps(), p.row_groups()
    ev = p.evaluate(p.hold_plan())

    def breach(*where):
        rows = np.full(p.n_rows, -1.0)
        for group, step in where:
            rows[np.flatnonzero((groups == group) & (steps == step))[0]] = 0.5
        return dataclasses.replace(ev, rows=rows)

    wall_late, near_soon = breach((0, 14)), breach((1, 3))
    wall_first = p.hazard_key(wall_late) < p.hazard_key(near_soon)
    assert wall_first == (order == "earliest")
    # the same first breach: the plan whose obstacle rows hold ranks first
    assert p.hazard_key(breach((1, 5))) < p.hazard_key(breach((0, 5)))


def _full_problem(ctrl, x0, ref):
    seen = []
    ctrl.problem_hook = lambda p, meta: seen.append(p)
    ctrl.reset()
    ctrl.step(0, x0, ref)
    ctrl.problem_hook = None
    return seen[0]


def test_safety_layer_counts():
    verdicts = [[None, "manoeuvre:brake"], ["uncertified", None], [None, "manoeuvre:brake"]]
    c = safety_layer_counts(verdicts)
    assert c == {
        "uav_steps": 6,
        "certified_as_planned": 3,
        "manoeuvres": 2,
        "uncertified": 1,
        "by_manoeuvre": {"brake": 2},
        "first_uncertified": {"k": 1, "uav": 0},
    }


def test_the_safety_horizon_is_a_time_whatever_the_sample_period():
    """Default: 9 s of look-ahead, 18 steps at the paper's 0.5 s and 36 at 0.25 s (a step
    count alone would halve the look-ahead of a faster-sampled scenario); an explicit
    ``safety_horizon`` (steps) wins, 0 included (the paper's setting); the controller's
    problems use it."""

    m = MPCSettings()
    assert m.safety_horizon is None and m.safety_time_s == 9.0
    assert [m.safety_steps(dt) for dt in (0.5, 0.25, 1.0, 0.4)] == [18, 36, 9, 23]
    assert MPCSettings(safety_horizon=10).safety_steps(0.25) == 10
    assert MPCSettings(safety_horizon=0).safety_steps(0.5) == 0
    assert MPCSettings(safety_time_s=3.0).safety_steps(0.5) == 6
    sc = course([thin_wall(44.0, thickness=2.0)], n=1)
    x0 = np.array([0.0, 0.0, 15.0, 0.0, 12.0, 0.0])
    for dt, steps in ((0.5, 18), (0.25, 36)):
        p, _ = single_uav_problem(dataclasses.replace(sc, dt=dt), x0, sc.mpc)
        assert p.safety_horizon == steps


@pytest.mark.parametrize(
    "key,value",
    [("safety_horizon", -1), ("clearance_substeps", -1), ("safety_time_s", -1.0)],
)
def test_bad_safety_settings_name_the_key(key, value):
    from swarmpc.framework.core.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match=f"mpc.{key}"):
        MPCSettings(**{key: value})


# --- the no-growth rule on a noisy position ----------------------------------------------------


def test_the_no_growth_requirement_never_drops_below_the_noise_floor():
    """A UAV 0.1 m above a building plans with min(R^p, current clearance) = 0.1 m; with
    position noise the controllers plan with the floor sqrt(3) E (faults.controller_view), so
    a measured position cannot walk the requirement into the roof."""
    from swarmpc.framework.mission.faults import FaultSettings

    roof = 10.0
    sc = course(
        [
            {
                "kind": "box",
                "name": "b",
                "x_m": 0.0,
                "y_m": 60.0,
                "half_width_x_m": 30.0,
                "half_width_y_m": 80.0,
                "z_max_m": roof,
            }
        ],
        n=1,
    )
    x0 = np.array([0.0, 0.0, 12.0, 0.0, roof + 0.1, 0.0])
    problem, _ = single_uav_problem(sc, x0)
    assert problem.clearance_flags[0, 1] == pytest.approx(0.1)
    _model, noisy = FaultSettings(position_noise_m=0.1).controller_view(sc.model, sc.mpc, sc.dt)
    e3 = math.sqrt(3.0) * 0.4  # E = 4 sigma per axis
    assert noisy.intrusion_floor == pytest.approx(e3)
    assert noisy.protection_radius == pytest.approx(sc.mpc.protection_radius + e3)
    problem, _ = single_uav_problem(sc, x0, noisy)
    assert problem.clearance_flags[0, 1] == pytest.approx(e3)


@pytest.mark.parametrize("bad", [-0.1, float("nan"), 2.5, True])
def test_intrusion_floor_outside_its_range_names_the_key(bad):
    from swarmpc.framework.core.errors import ConfigurationError

    with pytest.raises(ConfigurationError) as exc:
        MPCSettings(intrusion_floor=bad)
    assert "mpc.intrusion_floor" in str(exc.value)
    assert "in [0, 2] (the upper bound is protection_radius = 2 m)" in str(exc.value)

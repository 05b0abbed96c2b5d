"""Moving obstacles: constant velocity known to the UAVs, predicted over the horizon."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from swarmpc.obstacles.cylinder import Cylinder
from swarmpc.obstacles.sphere import Sphere

pytestmark = pytest.mark.long(seconds=11)


def _truth_clearance(sc, run):
    """Independent distances to the moving obstacles at every sample (analytic, in the test)."""
    pos = run.states[: run.steps_done + 1][..., [0, 1, 4]]
    t = run.times[: run.steps_done + 1, None, None]
    out = {}
    for o in sc.obstacles:
        c = pos - np.asarray(o.velocity) * t
        if isinstance(o, Sphere):
            d = np.linalg.norm(c - [o.x, o.y, o.z], axis=-1) - o.radius
        else:
            assert isinstance(o, Cylinder) and o.infinite
            d = np.hypot(c[..., 0] - o.x, c[..., 1] - o.y) - o.radius
        out[o.name] = d
    return out


@pytest.fixture(scope="module")
def crossing():
    sc = load_scenario("crossing")
    return sc, simulate(sc, solver_name="apcmpio")


def test_shipped_crossing_scenario_has_moving_obstacles(crossing):
    sc, _ = crossing
    assert all(o.moving for o in sc.obstacles)
    # they really cross the leader's path: within 1 m of the leader at some sample
    lead = sc.leader.states(sc.n_steps + 1)[:, [0, 1, 4]]
    t = sc.dt * np.arange(sc.n_steps + 1)
    for o in sc.obstacles:
        assert o.signed_distance_at(lead, t).min() < 0.0, o.name


def test_crossing_is_flown_without_collision_or_intrusion(crossing):
    sc, run = crossing
    rp = sc.mpc.protection_radius
    for name, d in _truth_clearance(sc, run).items():
        assert d.min() >= rp - 1e-5, name
    p = run.states[..., [0, 1, 4]]
    dd = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1) + np.eye(sc.n_uav) * 1e9
    assert dd.min() >= 2 * rp - 1e-5


@pytest.fixture(scope="module")
def planned_static(crossing):
    """The crossing flown by a controller that treats the obstacles as static."""
    sc, _ = crossing
    static = dataclasses.replace(
        sc, obstacles=tuple(o.with_velocity((0.0, 0.0, 0.0)) for o in sc.obstacles)
    )
    assert not any(o.moving for o in static.obstacles)
    return simulate(static, solver_name="apcmpio")


def test_the_same_flight_planned_against_static_obstacles_collides(crossing, planned_static):
    sc, _ = crossing
    worst = min(d.min() for d in _truth_clearance(sc, planned_static).values())
    assert worst < 0.0  # inside a moving obstacle: the prediction of its motion is needed


def test_activation_is_computed_in_the_obstacle_frame():
    s = MPCSettings()
    sphere = Sphere(name="s", x=100.0, y=0.0, z=10.0, radius=10.0)
    # UAV at the origin flying +x at 10 m/s (yaw from +Y towards +X: 90 deg)
    x = np.array([0.0, 0.0, 10.0, np.pi / 2, 10.0, 0.0])
    static = sphere.activation(x, s)
    assert static.detected
    # the sphere moves with the UAV: relative velocity zero, a ray of length zero never
    # reaches it, and it stays 90 m away
    along = sphere.with_velocity((10.0, 0.0, 0.0)).activation_at(x, 3.0, s)
    assert not along.detected
    # moving sideways out of the way at 30 m/s for 2 s: equivalent to a static sphere 60 m to
    # the side seen with the relative velocity (10, -30, 0)
    side = sphere.with_velocity((0.0, 30.0, 0.0))
    act = side.activation_at(x, 2.0, s)
    rel = np.array([0.0, -60.0, 0.0, np.arctan2(10.0, -30.0), 10.0, 0.0])
    rel[2] = np.hypot(10.0, 30.0)
    ref = sphere.activation(rel, s)
    assert act.detected == ref.detected
    assert act.ray_distance == pytest.approx(ref.ray_distance)
    if ref.xy_term is not None:
        assert act.xy_term[0] == pytest.approx(ref.xy_term[0])
        assert act.xy_term[1] == pytest.approx(ref.xy_term[1] + 60.0)


def test_velocity_round_trips_and_bad_velocity_is_named():
    sc = load_scenario("crossing")
    back = scenario_from_dict(scenario_to_dict(sc))
    for a, b in zip(sc.obstacles, back.obstacles, strict=True):
        np.testing.assert_array_equal(a.velocity, b.velocity)
    for bad, msg in (
        ("[1.0, 2.0]", "must be a list of 3 numbers"),
        ('"fast"', "must be a list of 3 numbers"),
        ("[1.0, nan, 0.0]", r"velocity_mps\[1\]"),
    ):
        with pytest.raises(ConfigurationError, match=msg) as exc:
            load_scenario("crossing", [f"obstacles[0].velocity_mps={bad}"])
        assert "obstacles[0].velocity_mps" in str(exc.value)


def test_verify_certifies_the_crossing_against_the_moving_obstacles(
    crossing, planned_static, tmp_path
):
    from swarmpc.framework.analysis.results import write_results
    from swarmpc.framework.analysis.verify import verify_result
    from swarmpc.framework.io.scenario import dump_scenario

    sc, run = crossing
    write_results(run, tmp_path / "moving")
    assert verify_result(tmp_path / "moving").passed
    # the flight planned against static obstacles, judged against the moving ones, fails
    write_results(planned_static, tmp_path / "static")
    (tmp_path / "static" / "scenario.toml").write_text(dump_scenario(sc))
    cert = verify_result(tmp_path / "static")
    assert not cert.passed

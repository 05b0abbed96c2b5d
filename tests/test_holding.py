"""The blocked-path rule: the leader holds on a circle before a dead end, and only there."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from course_helpers import WINDOW_WALL, course

from swarmpc.cli import main
from swarmpc.framework.control.holding import leader_states
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.framework.mission.formation import desired_positions

#: a 1 m thick wall across the whole workspace (x in [-120, 120] m) up to the ceiling, 150 m
#: ahead of the course's start: no way through, over or round
DEAD_END = {
    "kind": "wall",
    "name": "dead end",
    "x0_m": -120.0,
    "y0_m": 150.0,
    "x1_m": 120.0,
    "y1_m": 150.0,
    "thickness_m": 1.0,
    "z_max_m": 40.0,
}
WORKSPACE = {"x_min_m": -120.0, "x_max_m": 120.0, "z_min_m": 0.0, "z_max_m": 40.0}


def _dead_end(**kw):
    return course([DEAD_END], duration=kw.pop("duration", 40.0), v=8.0, workspace=WORKSPACE, **kw)


def _plan(sc):
    states, _, hold = leader_states(sc, sc.n_steps + 1)
    return states, hold


def test_a_dead_end_is_held_on_a_circle_whose_slots_keep_clear_of_the_wall():
    sc = _dead_end()
    given = sc.leader.states(sc.n_steps + 1)
    states, hold = _plan(sc)
    assert hold is not None and hold.blocked_by == "dead end" and hold.t_hold_s is not None
    kh = round(hold.t_hold_s / sc.dt)
    # the path is the given one up to the hold, then a circle of the documented size
    np.testing.assert_array_equal(states[: kh + 1, [0, 1, 3, 4]], given[: kh + 1, [0, 1, 3, 4]])
    rate = math.radians(8.0)
    assert hold.radius_m == pytest.approx(10.0 + 5.0 / rate)  # slots 10 m off the leader
    assert hold.speed_mps == pytest.approx(rate * hold.radius_m)
    circle = states[kh:, :2]
    centre = np.array(hold.centre_m[:2])
    half = rate * sc.dt / 2  # the samples lie on the circle through the sampled polygon
    np.testing.assert_allclose(
        np.linalg.norm(circle - centre, axis=1), hold.radius_m * half / math.sin(half), rtol=1e-9
    )
    turn = 1.0 if hold.turn == "right" else -1.0
    np.testing.assert_allclose(np.diff(states[kh:, 3]), turn * rate * sc.dt, rtol=1e-12)
    # independent geometry: every slot keeps R^p from the wall's faces (y = 149.5 m) and the
    # workspace's sides (|x| = 120 m) along the whole mission
    slots = desired_positions(states, sc.formation.offsets_over(sc.dt * np.arange(len(states))))
    assert np.max(slots[..., 1]) <= 149.5 - 2.0
    assert np.max(np.abs(slots[..., 0])) <= 120.0 - 2.0
    # the clearance the rule recorded for the slots along every step
    assert hold.clearance_m >= 2.0


def test_a_fast_leader_does_not_jump_the_wall_between_two_samples():
    # at 14 m/s the samples are 7 m apart: y = 147 m and 154 m, both more than R^p from the
    # 1 m wall at y = 150 m; the path between them meets it
    sc = course([DEAD_END], duration=30.0, v=14.0, workspace=WORKSPACE)
    y = sc.leader.states(sc.n_steps + 1)[:, 1]
    assert not np.any(np.abs(y - 150.0) < 2.5)
    hold = _plan(sc)[1]
    assert hold is not None and hold.blocked_by == "dead end" and hold.t_blocked_s == 11.0


def test_the_rule_leaves_a_passable_path_alone():
    # a wall with a window on the path, and the paper's scenario
    for sc in (course([WINDOW_WALL], duration=20.0), load_scenario("paper")):
        states, hold = _plan(sc)
        assert hold is None
        np.testing.assert_array_equal(states, sc.leader.states(sc.n_steps + 1))


def test_a_way_round_within_reach_is_not_a_dead_end_but_one_back_out_of_a_canyon_is():
    # the same wall, but ending 40 m east of the path: the way round is within reach
    short = dict(DEAD_END, x1_m=40.0)
    assert _plan(course([short], duration=40.0, v=8.0, workspace=WORKSPACE))[1] is None
    # a canyon 120 m wide, open toward the swarm: the way on is back out and round it
    canyon = [
        dict(DEAD_END, name="back", x0_m=-60.0, x1_m=60.0, y0_m=240.0, y1_m=240.0),
        dict(DEAD_END, name="west", x0_m=-60.0, x1_m=-60.0, y0_m=60.0, y1_m=240.0),
        dict(DEAD_END, name="east", x0_m=60.0, x1_m=60.0, y0_m=60.0, y1_m=240.0),
    ]
    sc = course(canyon, duration=45.0, v=8.0, workspace={"z_min_m": 0.0, "z_max_m": 40.0})
    hold = _plan(sc)[1]
    assert hold is not None and hold.blocked_by == "back" and hold.t_hold_s is not None


def test_no_circle_that_fits_leaves_the_path_and_says_so():
    narrow = dict(WORKSPACE, x_min_m=-40.0, x_max_m=40.0)
    sc = course([dict(DEAD_END, x0_m=-40.0, x1_m=40.0)], duration=40.0, v=8.0, workspace=narrow)
    states, hold = _plan(sc)
    assert hold is not None and hold.t_hold_s is None and hold.centre_m is None
    np.testing.assert_array_equal(states, sc.leader.states(sc.n_steps + 1))
    assert "no holding circle" in hold.describe()


def test_the_rule_can_be_switched_off():
    sc = _dead_end(mpc={"blocked_reference": "off"})
    states, hold = _plan(sc)
    assert hold is None
    np.testing.assert_array_equal(states, sc.leader.states(sc.n_steps + 1))


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("blocked_reference", "loiter", "'hold', 'off'"),
        ("hold_yaw_rate_degps", 0.0, "(0, 90]"),
        ("hold_slot_speed_mps", -1.0, "m/s"),
        ("hold_search_width_m", 0.0, "(0, 1000]"),
    ],
)
def test_bad_hold_settings_name_the_field_and_the_range(key, value, words):
    with pytest.raises(ConfigurationError) as err:
        _dead_end(mpc={key: value})
    assert f"mpc.{key}" in str(err.value) and words in str(err.value)


@pytest.mark.long(seconds=20)
def test_a_dead_end_flight_holds_and_is_certified(tmp_path, capsys):
    sc = _dead_end(duration=30.0)
    path = tmp_path / "dead_end.toml"
    from swarmpc.framework.io.scenario import dump_scenario

    path.write_text(dump_scenario(sc))
    assert main(["check", str(path)]) == 0
    assert "the leader holds from t =" in capsys.readouterr().out
    out = tmp_path / "run"
    assert main(["run", str(path), "--no-figures", "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "leader held on a circle from t =" in line and line.rstrip().endswith("; CERTIFIED")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["leader_hold"]["t_hold_s"] == _plan(sc)[1].t_hold_s
    assert summary["certificate"]["certified"]
    assert main(["verify", str(out)]) == 0

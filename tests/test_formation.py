"""Tests of the formation schedule (Table 4) and eq. 6. Expected values are hand-worked."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.mission.formation import (
    FormationPhase,
    FormationSchedule,
    desired_positions,
    desired_states,
)

HEXAGON = [(15, 0, 0), (7.5, 13, 4), (-7.5, 13, 4), (7.5, -13, -4), (-7.5, -13, -4), (-15, 0, 0)]
TRIANGLE = [
    (15, 0, 0),
    (3.75, 6.5, 4),
    (-3.75, 6.5, 4),
    (7.5, -13, -4),
    (-7.5, -13, -4),
    (-7.5, 0, 0),
]


def table4() -> FormationSchedule:
    return FormationSchedule(
        [
            FormationPhase(t_start=0.0, t_end=15.0, shape="hexagon", offsets=np.array(HEXAGON)),
            FormationPhase(t_start=15.0, t_end=100.0, shape="triangle", offsets=np.array(TRIANGLE)),
        ],
        duration=100.0,
    )


def leader(x=0.0, y=0.0, psi=0.0, z=0.0) -> np.ndarray:
    return np.array([x, y, 10.0, psi, z, 0.0])


def test_eq6_right_and_ahead_for_heading_plus_x():
    # leader at the origin, psi = 90 deg: flies along +X, so its right is -Y
    out = desired_positions(leader(psi=math.pi / 2), np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]]))
    np.testing.assert_allclose(out[0], [0, -1, 0], atol=1e-15)  # x_rd = 1: to the right
    np.testing.assert_allclose(out[1], [1, 0, 0], atol=1e-15)  # y_rd = 1: ahead
    np.testing.assert_allclose(out[2], [0, 0, 1], atol=1e-15)  # z_rd = 1: above


def test_eq6_heading_plus_y_and_minus_y():
    # psi = 0: heading +Y, right is +X (body frame = world frame)
    out = desired_positions(leader(x=5, y=7, z=2, psi=0.0), np.array([[1, 0, 0], [0, 1, 0]]))
    np.testing.assert_allclose(out, [[6, 7, 2], [5, 8, 2]], atol=1e-15)
    # psi = 180 deg: heading -Y, right is -X
    out = desired_positions(leader(psi=math.pi), np.array([[1, 0, 0], [0, 1, 0]]))
    np.testing.assert_allclose(out, [[-1, 0, 0], [0, -1, 0]], atol=1e-15)


def test_eq6_ahead_is_along_the_leader_velocity_for_any_heading():
    for psi in np.linspace(-7, 7, 29):
        heading = np.array([math.sin(psi), math.cos(psi)])  # eq. 3: (dx, dy) ~ (sin, cos)
        ahead, right = desired_positions(leader(psi=psi), np.array([[0, 1, 0], [1, 0, 0]]))
        np.testing.assert_allclose(ahead[:2], heading, atol=1e-12)
        # right of the heading: its cross product with the heading points down (z < 0)
        assert heading[0] * right[1] - heading[1] * right[0] == pytest.approx(-1.0)


def test_eq6_batched_shapes_and_hexagon_slot():
    lead = np.stack([leader(psi=0.0), leader(x=10, psi=math.pi / 2), leader(psi=math.pi)])
    out = desired_positions(lead, np.array(HEXAGON))
    assert out.shape == (3, 6, 3)
    # UAV 2 of the hexagon (7.5, 13, 4), leader at (10, 0, 0) heading +X:
    # right is -Y, ahead is +X -> (10 + 13, -7.5, 4)
    np.testing.assert_allclose(out[1, 1], [23, -7.5, 4], atol=1e-12)
    # per-time offsets (T, n, 3) broadcast with (T, 6)
    per_time = np.stack([np.array(HEXAGON), np.array(TRIANGLE), np.array(TRIANGLE)])
    out2 = desired_positions(lead, per_time)
    np.testing.assert_allclose(out2[0], out[0])
    np.testing.assert_allclose(out2[1, 1], [10 + 6.5, -3.75, 4], atol=1e-12)


def test_desired_states_yaw_is_leader_yaw():
    lead = np.stack([leader(psi=0.3), leader(psi=-2.0)])
    out = desired_states(lead, np.array(TRIANGLE))
    assert out.shape == (2, 6, 4)
    np.testing.assert_array_equal(out[0, :, 3], 0.3)
    np.testing.assert_array_equal(out[1, :, 3], -2.0)
    np.testing.assert_array_equal(out[..., :3], desired_positions(lead, np.array(TRIANGLE)))
    assert desired_states(leader(), np.array(HEXAGON)).shape == (6, 4)


def test_table4_schedule():
    sched = table4()
    assert sched.n_uav == 6
    assert sched.change_times == (15.0,)
    assert sched.phase_at(0.0).shape == "hexagon"
    assert sched.phase_at(14.5).shape == "hexagon"
    assert sched.phase_at(15.0).shape == "triangle"  # half-open [0, 15)
    assert sched.phase_at(100.0).shape == "triangle"  # the last interval is closed
    assert sched.phase_at(103.0).shape == "triangle"  # held beyond the end (MPC horizon)
    assert sched.phase_at(0.1 * 150).shape == "triangle"
    assert sched.phase_at(15.0 * (1 - 1e-12)).shape == "triangle"  # rounding tolerance
    np.testing.assert_array_equal(sched.offsets_at(3.0), HEXAGON)
    np.testing.assert_array_equal(sched.offsets_at(50.0), TRIANGLE)
    over = sched.offsets_over([14.0, 14.5, 15.0, 15.5])
    assert over.shape == (4, 6, 3)
    np.testing.assert_array_equal(over[1], HEXAGON)
    np.testing.assert_array_equal(over[2], TRIANGLE)


def test_phase_is_frozen_hashable_and_read_only():
    a = FormationPhase(t_start=0, t_end=15, shape="hexagon", offsets=HEXAGON)
    b = FormationPhase(t_start=0.0, t_end=15.0, shape="hexagon", offsets=np.array(HEXAGON))
    assert a == b and hash(a) == hash(b)
    assert len({a, b}) == 1
    assert a != FormationPhase(t_start=0, t_end=15, shape="hexagon", offsets=TRIANGLE)
    assert isinstance(a.offsets, np.ndarray) and a.offsets.shape == (6, 3)
    assert a.n_uav == 6
    with pytest.raises(ValueError):
        a.offsets[0, 0] = 1.0
    with pytest.raises(AttributeError):
        a.shape = "triangle"  # type: ignore[misc]
    src = np.array(HEXAGON, dtype=float)
    c = FormationPhase(t_start=0, t_end=1, shape="h", offsets=src)
    src[0, 0] = 99.0
    assert c.offsets[0, 0] == 15.0  # copied, not aliased


def phase(t0, t1, offsets=None, shape="p"):
    return FormationPhase(
        t_start=t0, t_end=t1, shape=shape, offsets=HEXAGON if offsets is None else offsets
    )


@pytest.mark.parametrize(
    ("phases", "duration", "path", "words"),
    [
        ([], 100.0, "formation", "at least one"),
        ([phase(1, 100)], 100.0, "formation[0].t_start", "start at 0"),
        ([phase(0, 15), phase(16, 100)], 100.0, "formation[1].t_start", "contiguous"),
        ([phase(0, 15), phase(10, 100)], 100.0, "formation[1].t_start", "t_end=15"),
        ([phase(0, 15), phase(15, 90)], 100.0, "formation[1].t_end", "at or after duration"),
        (
            [phase(0, 15), phase(15, 100, TRIANGLE[:5])],
            100.0,
            "formation[1].offsets",
            "same number",
        ),
        ([phase(0, 100)], 0.0, "duration", "positive"),
        (["hexagon"], 100.0, "formation[0]", "FormationPhase"),
    ],
)
def test_schedule_errors(phases, duration, path, words):
    with pytest.raises(ConfigurationError) as info:
        FormationSchedule(phases, duration)
    assert info.value.path == path
    assert path in str(info.value)
    assert words in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "path", "words"),
    [
        ({"t_end": 0.0}, "formation.t_end", "greater than t_start"),
        ({"t_start": math.nan}, "formation.t_start", "finite"),
        ({"offsets": [(1, 2)]}, "formation.offsets", "(n_uav, 3)"),
        ({"offsets": []}, "formation.offsets", "(n_uav, 3)"),
        ({"offsets": [(1, 2, math.inf)]}, "formation.offsets", "finite"),
        ({"offsets": [("a", 2, 3)]}, "formation.offsets", "triples"),
        ({"shape": ""}, "formation.shape", "non-empty"),
    ],
)
def test_phase_errors(kwargs, path, words):
    args = {"t_start": 0.0, "t_end": 10.0, "shape": "hexagon", "offsets": HEXAGON}
    args.update(kwargs)
    with pytest.raises(ConfigurationError) as info:
        FormationPhase(**args)
    assert info.value.path == path
    assert words in str(info.value)


def test_schedule_time_errors_and_shape_errors():
    sched = table4()
    with pytest.raises(ConfigurationError):
        sched.phase_at(-1.0)
    with pytest.raises(ConfigurationError):
        sched.phase_at(math.nan)
    with pytest.raises(ConfigurationError, match="leader state"):
        desired_positions(np.zeros(5), np.array(HEXAGON))
    with pytest.raises(ConfigurationError, match="offsets"):
        desired_positions(leader(), np.zeros((6, 2)))

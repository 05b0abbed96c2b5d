"""Tests of the virtual leader (section 2.3, Tables 2 and 3). Expected values are hand-worked."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.mission.leader import LeaderSegment, VirtualLeader

DEG = math.pi / 180.0

# Table 3: (t_start, t_end, yaw rate deg/s, climb rate m/s), v = 10 m/s throughout
TABLE3 = [
    (0.0, 24.0, -0.0833, 0.0),
    (24.0, 47.0, -0.3019, 0.0),
    (47.0, 50.5, -0.3019, 4.0),
    (50.5, 65.5, -2.5352, 0.0),
    (65.5, 69.0, -2.5352, -4.0),
    (69.0, 82.5, -2.5352, 0.0),
    (82.5, 86.0, -2.5352, -4.0),
    (86.0, 100.0, -1.0714, 0.0),
]


def paper_leader() -> VirtualLeader:
    segs = [
        LeaderSegment(t_start=a, t_end=b, v=10.0, yaw_rate=r * DEG, climb_rate=c)
        for a, b, r, c in TABLE3
    ]
    # Table 2 as read in docs/paper_reading.md, Table 2:
    # x=10, y=110, z=10, v=10, psi=100 deg, lambda=0
    initial = np.array([10.0, 110.0, 10.0, 100.0 * DEG, 10.0, 0.0])
    return VirtualLeader(initial, segs, dt=0.5)


def seg(t0, t1, v=1.0, yaw_rate=0.0, climb_rate=0.0) -> LeaderSegment:
    return LeaderSegment(t_start=t0, t_end=t1, v=v, yaw_rate=yaw_rate, climb_rate=climb_rate)


def test_straight_segment_heading_plus_x():
    # psi = 90 deg -> flies along +X; v = 10 m/s, climb 2 m/s, dt = 0.5
    lead = VirtualLeader(
        np.array([1.0, 2.0, 10.0, math.pi / 2, 3.0, 2.0]), [seg(0, 10, v=10, climb_rate=2)], 0.5
    )
    s = lead.state_at_sample(4)  # t = 2 s
    np.testing.assert_allclose(s, [1.0 + 20.0, 2.0, 10.0, math.pi / 2, 3.0 + 4.0, 2.0], atol=1e-12)


def test_straight_segment_heading_plus_y():
    lead = VirtualLeader(np.zeros(6) + [0, 0, 5, 0, 0, 0], [seg(0, 10, v=5)], 1.0)
    np.testing.assert_allclose(lead.state_at(3.0), [0.0, 15.0, 5.0, 0.0, 0.0, 0.0], atol=1e-12)


def test_constant_yaw_rate_flies_a_square():
    # v = 1, dt = 1, yaw rate 90 deg/s, from psi = 0 (heading +Y):
    # (0,0) -> (0,1) [psi 90] -> (1,1) [psi 180] -> (1,0) [psi 270] -> (0,0) [psi 360]
    lead = VirtualLeader(np.array([0, 0, 1.0, 0, 0, 0]), [seg(0, 100, yaw_rate=math.pi / 2)], 1.0)
    st = lead.states(5)
    np.testing.assert_allclose(st[:, 0], [0, 0, 1, 1, 0], atol=1e-12)
    np.testing.assert_allclose(st[:, 1], [0, 1, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(st[:, 3], [0, math.pi / 2, math.pi, 1.5 * math.pi, 2 * math.pi])


def test_yaw_after_known_time_is_rate_times_time():
    # 0.1 rad/s over 7.5 s (15 samples of 0.5 s) from 0.3 rad, not wrapped
    lead = VirtualLeader(np.array([0, 0, 2.0, 0.3, 0, 0]), [seg(0, 50, v=2, yaw_rate=0.1)], 0.5)
    assert lead.state_at(7.5)[3] == pytest.approx(0.3 + 0.75, abs=1e-12)
    # 100 s at -0.1 rad/s goes negative and is not wrapped
    neg = VirtualLeader(np.array([0, 0, 2.0, 0.3, 0, 0]), [seg(0, 50, v=2, yaw_rate=-0.1)], 0.5)
    assert neg.state_at(40.0)[3] == pytest.approx(0.3 - 4.0, abs=1e-12)


def test_paper_leader_start():
    s = paper_leader().state_at_sample(0)
    np.testing.assert_allclose(s, [10.0, 110.0, 10.0, 100.0 * DEG, 10.0, 0.0], atol=0)


def test_paper_leader_altitudes():
    lead = paper_leader()
    # climb 4 m/s over the 3.5 s of [47, 50.5): 10 + 14 = 24
    assert lead.state_at(47.0)[4] == pytest.approx(10.0, abs=1e-9)
    assert lead.state_at(50.5)[4] == pytest.approx(24.0, abs=1e-9)
    assert lead.state_at(65.5)[4] == pytest.approx(24.0, abs=1e-9)
    # descend 4 m/s over [65.5, 69): 24 - 14 = 10; over [82.5, 86): 10 - 14 = -4
    assert lead.state_at(69.0)[4] == pytest.approx(10.0, abs=1e-9)
    assert lead.state_at(82.5)[4] == pytest.approx(10.0, abs=1e-9)
    assert lead.state_at(86.0)[4] == pytest.approx(-4.0, abs=1e-9)
    assert lead.state_at(100.0)[4] == pytest.approx(-4.0, abs=1e-9)


def test_paper_leader_sample_and_hold_at_a_boundary():
    lead = paper_leader()
    # the segment active at t_k rules [t_k, t_k + dt): at t = 47 the climb rate is already 4
    s94, s95 = lead.state_at_sample(94), lead.state_at_sample(95)
    assert (s94[5], s94[4]) == (4.0, 10.0)
    assert s95[4] == pytest.approx(12.0, abs=1e-12)
    assert lead.state_at(50.5)[5] == 0.0
    assert lead.state_at(50.0)[5] == 4.0


def test_paper_leader_yaw():
    lead = paper_leader()
    # 100 - 0.0833 * 24 = 98.0008 deg; then -0.3019 deg/s for 26.5 s: 98.0008 - 8.00035
    assert lead.state_at(24.0)[3] == pytest.approx(98.0008 * DEG, abs=1e-12)
    assert lead.state_at(50.5)[3] == pytest.approx((98.0008 - 0.3019 * 26.5) * DEG, abs=1e-12)
    # horizontal speed is 10 m/s at every sample; the path length over 10 s is 100 m
    st = lead.states(201)
    assert np.all(st[:, 2] == 10.0)
    steps = np.hypot(np.diff(st[:, 0]), np.diff(st[:, 1]))
    np.testing.assert_allclose(steps, 5.0, atol=1e-12)


def test_beyond_last_segment_keeps_rates():
    lead = paper_leader()
    s200, s210 = lead.state_at_sample(200), lead.state_at_sample(210)  # 100 s, 105 s
    assert s210[3] - s200[3] == pytest.approx(-1.0714 * DEG * 5.0, abs=1e-12)
    assert s210[4] == pytest.approx(-4.0, abs=1e-9)
    assert s210[2] == 10.0


def test_states_match_samples_and_cache_extends():
    lead = paper_leader()
    first = lead.states(206)  # 100 s plus a horizon of 6
    assert first.shape == (206, 6)
    later = lead.state_at_sample(1000)
    again = lead.states(206)
    np.testing.assert_array_equal(first, again)
    assert later.shape == (6,)
    for k in (0, 1, 47, 205):
        np.testing.assert_array_equal(lead.state_at_sample(k), first[k])
    np.testing.assert_array_equal(lead.states_between(10, 16), first[10:16])
    # copies: mutating a result must not touch the cache
    first[:] = 0.0
    assert lead.state_at_sample(1)[0] != 0.0


def test_state_at_tolerance_and_interpolation():
    lead = VirtualLeader(np.array([0, 0, 2.0, 0, 0, 0]), [seg(0, 10, v=2)], 0.5)
    np.testing.assert_array_equal(lead.state_at(1.5 * (1 + 1e-12)), lead.state_at_sample(3))
    # halfway between samples 2 and 3 (y = 2 and 3): linear interpolation gives 2.5
    assert lead.state_at(1.25)[1] == pytest.approx(2.5)


def test_boundary_rounding_with_dt_0_1():
    # 0.1 * 240 rounds; the climb must start exactly at sample 240 (t = 24)
    lead = VirtualLeader(
        np.array([0, 0, 1.0, 0, 0, 0]), [seg(0, 24), seg(24, 30, climb_rate=1)], 0.1
    )
    assert lead.state_at_sample(239)[5] == 0.0
    assert lead.state_at_sample(240)[5] == 1.0
    assert lead.state_at_sample(250)[4] == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"t_start": 0.0, "t_end": 0.0}, "t_end"),
        ({"t_start": 5.0, "t_end": 1.0}, "t_end"),
        ({"v": -1.0}, "v"),
        ({"yaw_rate": math.nan}, "yaw_rate"),
        ({"climb_rate": math.inf}, "climb_rate"),
        ({"t_end": "soon"}, "t_end"),
    ],
)
def test_segment_validation(kwargs, word):
    args = {"t_start": 0.0, "t_end": 1.0, "v": 1.0, "yaw_rate": 0.0, "climb_rate": 0.0}
    args.update(kwargs)
    with pytest.raises(ConfigurationError) as info:
        LeaderSegment(**args)
    assert info.value.path == "leader.segments"
    assert word in str(info.value)


def test_leader_validation():
    init = np.array([0, 0, 1.0, 0, 0, 0])
    with pytest.raises(ConfigurationError, match="at least one segment"):
        VirtualLeader(init, [], 0.5)
    with pytest.raises(ConfigurationError, match="start at 0") as info:
        VirtualLeader(init, [seg(1, 2)], 0.5)
    assert info.value.path == "leader.segments[0].t_start"
    with pytest.raises(ConfigurationError, match="contiguous") as info:
        VirtualLeader(init, [seg(0, 2), seg(3, 4)], 0.5)
    assert info.value.path == "leader.segments[1].t_start"
    with pytest.raises(ConfigurationError, match="contiguous"):
        VirtualLeader(init, [seg(0, 2), seg(1, 4)], 0.5)
    with pytest.raises(ConfigurationError) as info:
        VirtualLeader(init, [seg(0, 2)], 0.0)
    assert info.value.path == "dt"
    with pytest.raises(ConfigurationError, match=r"shape \(6,\)"):
        VirtualLeader(np.zeros(5), [seg(0, 2)], 0.5)
    with pytest.raises(ConfigurationError, match="speed"):
        VirtualLeader(np.array([0, 0, 3.0, 0, 0, 0]), [seg(0, 2)], 0.5)
    with pytest.raises(ConfigurationError, match="vertical speed"):
        VirtualLeader(np.array([0, 0, 1.0, 0, 0, 1.0]), [seg(0, 2)], 0.5)
    lead = VirtualLeader(init, [seg(0, 2)], 0.5)
    with pytest.raises(ConfigurationError):
        lead.state_at_sample(-1)
    with pytest.raises(ConfigurationError):
        lead.state_at(-0.5)

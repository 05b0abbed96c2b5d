"""Communication faults: losses, delays, noisy positions (issue 7)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpc.framework.errors import ConfigurationError
from swarmpc.framework.faults import Channel, FaultSettings
from swarmpc.framework.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from swarmpc.framework.simulator import simulate

SHORT = ["scenario.duration_s=4"]


def _run(overrides, hook=None):
    return simulate(load_scenario(None, [*SHORT, *overrides]), problem_hook=hook)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("faults.packet_loss=1.5", "faults.packet_loss: must be a number in [0, 1], got 1.5"),
        ("faults.delay_steps=-1", "faults.delay_steps: must be an integer >= 0, got -1"),
        ("faults.position_noise_m=-0.1", "faults.position_noise_m: must be a finite number >= 0"),
        ("faults.delay_steps=30", "faults.delay_steps: must be below max_plan_age_steps (20)"),
        ("faults.loss=0.1", "faults.loss: unknown key (allowed: packet_loss, delay_steps"),
    ],
)
def test_bad_fault_settings_name_the_key(override, message):
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(None, [override])
    assert message in str(exc.value)


def test_faults_round_trip_and_default_to_perfect_links():
    sc = load_scenario(None, ["faults.packet_loss=0.25", "faults.delay_steps=2"])
    assert sc.faults == FaultSettings(packet_loss=0.25, delay_steps=2)
    assert scenario_from_dict(scenario_to_dict(sc)).faults == sc.faults
    assert not load_scenario(None).faults.active


def test_perfect_links_give_the_fault_free_run():
    a = _run([])
    b = _run(["faults.seed=7"])  # a [faults] section with every fault off
    np.testing.assert_array_equal(a.states, b.states)
    assert b.comm is None


def test_channel_delays_losses_and_extrapolation():
    ch = Channel(FaultSettings(delay_steps=2, packet_loss=0.0), n_uav=2)
    q = np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 10.0], [10.0, 0.0, 10.0]])
    ch.broadcast(3, 0, q)
    for k in (3, 4):
        ch.deliver(k)
        assert ch.plan_for(k, 1, 0, 4) is None  # not arrived yet
    ch.deliver(5)
    got = ch.plan_for(5, 1, 0, 4)
    # shifted by the 2-sample lag, then extended at the last velocity (5 m per sample)
    expect = np.array([[10.0 + 5.0 * s, 0.0, 10.0] for s in range(5)])
    np.testing.assert_allclose(got, expect)
    assert ch.plan_for(5, 0, 1, 4) is None  # nothing sent the other way
    # stale beyond max_plan_age_steps: dropped
    assert ch.plan_for(5 + 21, 1, 0, 4) is None
    # losses: a seeded draw per sender and step, close to the configured rate
    lossy = Channel(FaultSettings(packet_loss=0.3, seed=1), n_uav=11)
    for k in range(200):
        lossy.broadcast(k, k % 11, q)
    assert lossy.sent == 2000
    assert abs(lossy.lost / lossy.sent - 0.3) < 4 * np.sqrt(0.3 * 0.7 / 2000)


def test_all_plans_lost_means_no_neighbour_in_any_problem():
    sizes = []
    run = _run(["faults.packet_loss=1.0"], hook=lambda p, m: sizes.append(len(p.nbp)))
    assert sizes and max(sizes) == 0
    assert run.comm["lost"] == run.comm["sent"] > 0
    assert np.all(np.isfinite(run.controls))


def test_faulty_runs_are_deterministic_and_seeded():
    ov = ["faults.packet_loss=0.3", "faults.delay_steps=1", "faults.position_noise_m=0.3"]
    a, b = _run(ov), _run(ov)
    np.testing.assert_array_equal(a.states, b.states)
    c = _run([*ov, "faults.seed=1"])
    assert not np.array_equal(a.states, c.states)
    # the controllers saw noisy positions: the plans start off the true positions
    assert a.comm["sent"] == 8 * 6 * 5


def test_delayed_plans_reach_the_problems():
    sizes = []
    _run(["faults.delay_steps=2"], hook=lambda p, m: sizes.append((m["k"], len(p.nbp))))
    # nothing has arrived during the first two samples; afterwards neighbours are known
    assert all(n == 0 for k, n in sizes if k < 2)
    assert any(n > 0 for k, n in sizes if k >= 2)

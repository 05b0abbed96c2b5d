"""Communication faults: losses, delays, noisy positions, and the margins that keep them safe."""

from __future__ import annotations

import math
from dataclasses import replace as dataclasses_replace

import numpy as np
import pytest

from swarmpc.framework.analysis.metrics import run_metrics, table5_violations
from swarmpc.framework.control.priority import hold_order
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from swarmpc.framework.mission.faults import (
    Channel,
    FaultSettings,
    MarginRule,
    closing_pair,
    held_margin,
)

pytestmark = pytest.mark.long(seconds=19)

SHORT = ["scenario.duration_s=4"]


def _run(overrides, hook=None):
    return simulate(load_scenario(None, [*SHORT, *overrides]), problem_hook=hook)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (
            "faults.packet_loss=1.5",
            "faults.packet_loss: must be a finite number in [0, 1], got 1.5",
        ),
        ("faults.delay_steps=-1", "faults.delay_steps: must be an integer >= 0, got -1"),
        ("faults.position_noise_m=-0.1", "faults.position_noise_m: must be a finite number >= 0"),
        ("faults.delay_steps=30", "faults.delay_steps: must be below max_plan_age_steps (20)"),
        ("faults.loss=0.1", "faults.loss: unknown key (allowed: packet_loss, delay_steps"),
        ("faults.stale_margin=some", 'faults.stale_margin: must be "reachable", "none" or a'),
        ("faults.stale_margin=-1", 'faults.stale_margin: must be "reachable", "none" or a'),
        ("faults.stale_margin_cap_m=-1", "faults.stale_margin_cap_m: must be a number >= 0"),
        ("faults.noise_bound_sigmas=0", "faults.noise_bound_sigmas: must be a finite number > 0"),
        ("faults.margin_growth=grow", "faults.margin_growth: must be one of 'held', 'free'"),
        ("faults.priority_hold_m=-1", "faults.priority_hold_m: must be a finite number >= 0"),
        ("faults.launch_exchange=1", "faults.launch_exchange: must be true or false, got 1"),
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
    ov = ["faults.packet_loss=1.0", "faults.launch_exchange=false"]
    run = _run(ov, hook=lambda p, m: sizes.append(len(p.nbp)))
    assert sizes and max(sizes) == 0
    assert run.comm["lost"] == run.comm["sent"] > 0
    assert np.all(np.isfinite(run.controls))


def test_the_launch_exchange_gives_every_uav_the_first_plans():
    seen = []
    run = _run(["faults.packet_loss=1.0"], hook=lambda p, m: seen.append((m["k"], len(p.nbp))))
    # every in-flight message is lost, but the plans of k = 0 were exchanged before the
    # launch: the UAVs keep one another's first plans, aged, for the whole (4 s) run
    assert run.comm["lost"] == run.comm["sent"] > 0  # the exchange is not a broadcast
    assert all(n > 0 for k, n in seen if k >= 1)
    ch = Channel(FaultSettings(delay_steps=3, packet_loss=1.0), n_uav=2)
    q = np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 10.0]])
    ch.broadcast(0, 0, q, launch=True)
    ch.deliver(0)
    got = ch.received(2, 1, 0, 2)
    assert got.age == 2 and ch.sent == 0
    np.testing.assert_allclose(got.positions[:, 0], [10.0, 15.0, 20.0])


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
    ov = ["faults.delay_steps=2", "faults.launch_exchange=false"]
    _run(ov, hook=lambda p, m: sizes.append((m["k"], len(p.nbp))))
    # nothing has arrived during the first two samples; afterwards neighbours are known
    assert all(n == 0 for k, n in sizes if k < 2)
    assert any(n > 0 for k, n in sizes if k >= 2)
    # with the launch exchange (the default) the first plans are known from the start
    sizes.clear()
    _run(["faults.delay_steps=2"], hook=lambda p, m: sizes.append((m["k"], len(p.nbp))))
    assert all(n > 0 for k, n in sizes if k == 1)


# --- margins: noise tightening (eq. 3), stale plans ------------------------------------------
PAPER = load_scenario(None)
MODEL = PAPER.model
DT = PAPER.dt


def test_tightened_limits_are_the_eq3_effect_of_a_z_error():
    e = 4 * 0.2  # noise_bound_sigmas x sigma
    m = MODEL.tightened(e, DT)
    # a z error e enters the vertical rate as e / beta_z and lambda(k+1) as e tau / beta_z
    assert m.dlambda_max == pytest.approx(MODEL.dlambda_max - e / MODEL.beta_z) == 3.2
    assert m.lambda_max == pytest.approx(MODEL.lambda_max - e * DT / MODEL.beta_z) == 4.6
    assert m.lambda_min == pytest.approx(MODEL.lambda_min + e * DT / MODEL.beta_z) == -4.6
    # x, y, z errors do not enter v or psi (eq. 3): those limits are unchanged
    assert (m.dv_max, m.dpsi_max, m.v_min, m.v_max) == (
        MODEL.dv_max,
        MODEL.dpsi_max,
        MODEL.v_min,
        MODEL.v_max,
    )
    assert MODEL.tightened(0.0, DT) is MODEL
    with pytest.raises(ConfigurationError, match="no admissible vertical rate"):
        MODEL.tightened(5.0, DT)
    # what the controllers plan with: that model and R^p grown by the Euclidean bound
    f = FaultSettings(position_noise_m=0.2)
    planned, settings = f.controller_view(MODEL, PAPER.mpc, DT)
    assert planned == m
    assert settings.protection_radius == pytest.approx(
        PAPER.mpc.protection_radius + math.sqrt(3) * e
    )
    assert FaultSettings(delay_steps=2).controller_view(MODEL, PAPER.mpc, DT) == (
        MODEL,
        PAPER.mpc,
    )


def test_tightened_box_at_the_measured_state_keeps_table5_on_the_true_state():
    rng = np.random.default_rng(0)
    e = 0.8
    m = MODEL.tightened(e, DT)
    worst = -np.inf
    for _ in range(2000):
        x = np.array(
            [
                0.0,
                0.0,
                rng.uniform(5, 15),
                rng.uniform(0, 6),
                rng.uniform(5, 60),
                rng.uniform(-4.6, 4.6),
            ]
        )
        err = rng.uniform(-e, e, 3)
        seen = x.copy()
        seen[[0, 1, 4]] += err
        lo, hi = m.admissible_box(seen, DT)
        u = lo + rng.uniform(0, 1, 3) * (hi - lo)
        u[rng.integers(3)] = (lo if rng.random() < 0.5 else hi)[0]  # corners too
        u = np.clip(u, lo, hi)
        xn = MODEL.step_batch(x, u, DT)
        rows = MODEL.step_rows(x, xn, u, DT)
        worst = max(worst, float(np.max(rows)))
    assert worst <= 1e-9


def test_stale_plan_bound_holds_for_every_admissible_replan():
    """D_reach + D_plan bounds how far a sender that re-plans freely (inside eq. 5) ends up
    from the row of its old plan; a = 0 and a = 1 need no stale margin."""
    rule = FaultSettings(stale_margin_cap_m=math.inf).margin_rule(MODEL, DT)
    a_max, c_max = MODEL.velocity_change_bounds()
    assert a_max == pytest.approx(math.hypot(4.0, 15.0 * math.radians(10.0), 4.0))
    assert c_max == pytest.approx(math.hypot(30.0, 10.0))
    step = a_max * DT**2
    assert [rule.reach(n) for n in range(1, 7)] == pytest.approx(
        [0, 0, step, 3 * step, 6 * step, 10 * step]
    )
    rng = np.random.default_rng(1)
    n_max, worst = 7, 0.0
    for _ in range(300):
        x0 = np.array([0.0, 0.0, rng.uniform(5, 15), rng.uniform(0, 6), 30.0, rng.uniform(-5, 5)])

        def fly(first, x0=x0):
            xs, x = [x0], x0
            for s in range(n_max):
                lo, hi = MODEL.admissible_box(x, DT)
                u = first if s == 0 else lo + rng.integers(0, 2, 3) * (hi - lo)
                x = MODEL.step_batch(x, np.clip(u, lo, hi), DT)
                xs.append(x)
            return np.array(xs)[:, [0, 1, 4]]

        lo, hi = MODEL.admissible_box(x0, DT)
        u0 = lo + rng.uniform(0, 1, 3) * (hi - lo)
        plan, true = fly(u0), fly(u0)  # the same first command, then different re-plans
        for age in range(n_max - 1):
            n = age + 2
            if n > n_max:
                break
            bound = rule.stale(plan, age)
            gap = float(np.linalg.norm(true[n] - plan[n]))
            assert gap <= bound + 1e-9
            worst = max(worst, gap / max(bound, 1e-9) if bound > 0 else 0.0)
        assert rule.stale(plan, 0) == pytest.approx(0.0, abs=1e-9)
    assert worst > 0.5  # the bound is not vacuous: bang-bang re-plans come close to it


def test_margins_scale_cap_noise_and_held():
    q = np.array([[0.0, 5.0 * s, 20.0] for s in range(6)])  # straight at 10 m/s
    full = FaultSettings(stale_margin_cap_m=math.inf).margin_rule(MODEL, DT)
    assert full.margin(q, 4) == pytest.approx(full.reach(6))
    assert FaultSettings(stale_margin="none").margin_rule(MODEL, DT).margin(q, 4) == 0.0
    half = FaultSettings(stale_margin=0.5, stale_margin_cap_m=math.inf).margin_rule(MODEL, DT)
    assert half.margin(q, 4) == pytest.approx(0.5 * full.reach(6))
    assert FaultSettings(stale_margin_cap_m=3.0).margin_rule(MODEL, DT).margin(q, 4) == 3.0
    noisy = FaultSettings(position_noise_m=0.2, stale_margin="none").margin_rule(MODEL, DT)
    # the sender's own error at n = 2: x, y exactly, z with |1 - tau^2 / beta_z| = 0.75
    assert noisy.noise(0) == pytest.approx(0.8 * math.sqrt(2 + 0.75**2))
    assert isinstance(noisy, MarginRule)
    # held: never more than the separation the receiver holds at k + 1
    assert held_margin(6.0, np.zeros(3), np.array([9.0, 0.0, 0.0]), 4.0) == 5.0
    assert held_margin(6.0, np.zeros(3), np.array([20.0, 0.0, 0.0]), 4.0) == 6.0
    assert held_margin(6.0, np.zeros(3), np.array([3.0, 0.0, 0.0]), 4.0) == 0.0


def test_noise_is_clipped_at_the_bound():
    ch = Channel(FaultSettings(position_noise_m=1.0, noise_bound_sigmas=0.5), n_uav=200)
    seen = ch.measure(0, np.zeros((200, 6)), (0, 1, 4))
    assert np.max(np.abs(seen[:, [0, 1, 4]])) == pytest.approx(0.5)
    assert np.all(seen[:, [2, 3, 5]] == 0.0)  # only the positions are measured with noise


def _crossing(faults, duration=12.0):
    """Two UAVs that swap their slots diagonally across each other at one altitude (no
    obstacles): UAV B (lower priority once they are close) must get past UAV A with only
    A's delayed, partly lost plans."""
    d = scenario_to_dict(PAPER)
    d["scenario"].update(duration_s=duration, name="crossing-pair")
    straight = {"t_start_s": 0.0, "t_end_s": duration, "v_mps": 10.0}
    d["leader"] = {
        "x_m": 0.0,
        "y_m": 0.0,
        "z_m": 20.0,
        "v_mps": 10.0,
        "psi_deg": 0.0,
        "lambda_mps": 0.0,
        "segments": [{**straight, "yaw_rate_degps": 0.0, "climb_rate_mps": 0.0}],
    }
    d["uavs"] = [
        {
            "name": n,
            "x_m": x,
            "y_m": y,
            "z_m": 20.0,
            "v_mps": 10.0,
            "psi_deg": 0.0,
            "lambda_mps": 0.0,
        }
        for n, x, y in (("A", -15.0, -10.0), ("B", 15.0, 10.0))
    ]
    offsets = [[15.0, 10.0, 0.0], [-15.0, -10.0, 0.0]]
    d["formation"] = [
        {"t_start_s": 0.0, "t_end_s": duration, "shape": "swap", "offsets_m": offsets}
    ]
    d["obstacles"] = []
    d["faults"] = faults
    return scenario_from_dict(d)


def test_stale_plans_of_a_crossing_neighbour_keep_the_separation():
    faults = {"packet_loss": 0.3, "delay_steps": 3}
    rp = PAPER.mpc.protection_radius
    m = run_metrics(simulate(_crossing(faults))).safety
    assert m.separation_violations == 0 and m.min_separation_m >= 2 * rp
    # the same channel without the stale-plan margin flies into the protection zones
    # (measured: 11.4 m with the margin, 3.6 m without)
    bare = run_metrics(simulate(_crossing({**faults, "stale_margin": "none"}))).safety
    assert bare.min_separation_m < 2 * rp < m.min_separation_m - 2.0


def test_a_closing_pair_keeps_the_margin_both_ways():
    faults = {"delay_steps": 3}
    rp = PAPER.mpc.protection_radius

    def required(extra):
        seen = {}  # (k, uav) -> the largest separation a problem asks for
        hook = lambda p, m: seen.update(  # noqa: E731
            {(m["k"], m["uav"]): float(p.nbf[:, 2].max()) if len(p.nbf) else 0.0}
        )
        simulate(_crossing({**faults, **extra}), problem_hook=hook)
        return seen

    both, one = required({}), required({"mutual_margin": "off"})
    # once A and B turn towards each other (measured: k = 7, 8) each asks for more than
    # 2 R^p: the lower one from the higher one's stale plan, the higher one (mutual) from
    # the lower one's; without the mutual margin the higher one keeps 2 R^p at every step
    assert any(min(both[(k, 0)], both[(k, 1)]) > 2 * rp + 1.0 for k in range(12))
    assert all(min(one[(k, 0)], one[(k, 1)]) <= 2 * rp + 1e-9 for k in range(1, 12))


def test_noisy_positions_keep_table5_on_the_true_state(monkeypatch):
    ov = ["scenario.duration_s=10", "faults.position_noise_m=0.2"]
    run = simulate(load_scenario(None, ov))
    K = run.steps_done
    assert table5_violations(run.states[: K + 1], MODEL, DT)["total"] == 0
    # planning with the scenario's limits at the measured state breaks them on the true one
    monkeypatch.setattr(FaultSettings, "controller_view", lambda self, m, s, dt: (m, s))
    raw = simulate(load_scenario(None, ov))
    assert table5_violations(raw.states[: K + 1], MODEL, DT)["dlambda_rate"] > 0


def test_held_priority_keeps_the_order_of_close_pairs_only():
    new = {0: 1, 1: 2, 2: 3}  # this sample's agreement
    old = {2: 1, 1: 2, 0: 3}  # the previous sample's
    pos = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    # 0 and 2 are 5 m apart: 2 stays above 0; 1 is far from both and keeps its new place
    held = hold_order(new, old, pos, 10.0)
    assert list(held) == [1, 2, 0] and held == {1: 1, 2: 2, 0: 3}
    assert hold_order(new, old, pos, 0.0) == new  # nothing held: the agreement
    assert hold_order(new, old, pos, 4.0) == new  # no pair that close
    every = hold_order(new, old, pos, 1e3)  # every pair held: the previous order
    assert every == old and list(every) == [2, 1, 0]


def test_held_priority_is_applied_by_the_faulty_channel():
    held = _run(["faults.delay_steps=2", "faults.priority_hold_m=1000"])
    # holding every pair: the ranks of the first sample for the whole run
    assert (held.priority == held.priority[0]).all()
    free = _run(["faults.delay_steps=2"])
    assert (free.priority != free.priority[0]).any()


def test_closing_pair_is_the_closest_approach_of_the_continuations():
    p_i, v_i = np.array([0.0, -30.0, 10.0]), np.array([0.0, 10.0, 0.0])
    p_j, v_j = np.array([-30.0, 3.0, 10.0]), np.array([10.0, 0.0, 0.0])
    # independent: the distance on a fine time grid
    t = np.linspace(0.0, 5.0, 50001)
    d = np.linalg.norm((p_i - p_j)[None] + t[:, None] * (v_i - v_j)[None], axis=1)
    assert closing_pair(p_i, v_i, p_j, v_j, 5.0) == pytest.approx(d.min(), abs=1e-3)
    assert closing_pair(p_i, v_i, p_j, v_j, 5.0) == pytest.approx(3.0 / math.sqrt(2.0))
    # too short a horizon to meet; parallel flight keeps the distance; moving apart: now
    assert closing_pair(p_i, v_i, p_j, v_j, 1.0) == pytest.approx(d[10000])
    assert closing_pair(p_i, v_i, p_i + 7.5, v_i, 5.0) == pytest.approx(7.5 * math.sqrt(3.0))
    assert closing_pair(p_i, -v_i, p_j, v_j, 5.0) == pytest.approx(np.linalg.norm(p_i - p_j))


def test_fault_rows_count_protection_zone_growth_on_the_true_states(tmp_path):
    """The fault sweep's zone column is the rule of ``swarmpc verify`` (an intrusion may not
    grow beyond the start's) counted on the true states, and the report prints it."""
    from swarmpc.validation.fault_flights import fault_task, write_fault_report

    sc = load_scenario(None, ["scenario.duration_s=3"])
    row = fault_task(sc, 0.0, 0, 0.1, 0)
    faults = dataclasses_replace(sc.faults, position_noise_m=0.1)
    run = simulate(dataclasses_replace(sc, faults=faults))
    pos, _ = sc.model.kinematics(run.states[: run.steps_done + 1])
    rp = sc.mpc.protection_radius
    grown = 0
    for o in sc.obstacles:
        sd = o.signed_distance_at(pos, run.times[: run.steps_done + 1, None])  # (K + 1, n)
        grown += int(np.sum(np.minimum(rp, sd[:1]) - sd[1:] > 1e-6))
    assert row["zone_growth_samples"] == grown
    md = write_fault_report([row], tmp_path, "test", rp).read_text()
    assert "zone growth (samples)" in md
    assert f"{1 if grown else 0} of 1 cells have samples deeper in a protection zone" in md

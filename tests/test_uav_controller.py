"""Single-UAV controller: same answers as the swarm controller, priority agreement, neighbour
plans, input validation, and the distributed example."""

from __future__ import annotations

import dataclasses
import importlib.util
import itertools
import pathlib
import sys

import numpy as np
import pytest

from swarmpc.framework.control.controller import SwarmController
from swarmpc.framework.control.priority import priority_order, threat_level
from swarmpc.framework.control.simulator import make_solver
from swarmpc.framework.control.uav_controller import (
    NeighbourPlan,
    PriorityClaim,
    UAVController,
    agree_priorities,
)
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.framework.mission.formation import desired_states

EXAMPLE = pathlib.Path(__file__).resolve().parents[1] / "examples" / "distributed_uav.py"
POS = [0, 1, 4]  # x, y, z in the semi-decoupled state [x, y, v, psi, z, lambda]


@pytest.fixture(scope="module")
def paper():
    return load_scenario(None)


def slots(sc, n_steps, n_uav=None):
    """Leader (T, 6) and references (T, n, 4) of the first ``n_uav`` UAVs."""
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    leader = sc.leader.states(n_steps + hmax + 1)
    offsets = sc.formation.offsets_over(sc.dt * np.arange(len(leader)))[:, :n_uav]
    return leader, desired_states(leader, offsets), hmax


def uav_controller(sc, i, hook=None):
    return UAVController(
        uav_id=i,
        model=sc.model,
        obstacles=sc.obstacles,
        settings=sc.mpc,
        solver=make_solver(sc.solver_name, sc.solver_options),
        dt=sc.dt,
        seed=sc.seed,
        problem_hook=hook,
    )


def swarm_controller(sc, hook=None):
    return SwarmController(
        model=sc.model,
        obstacles=sc.obstacles,
        settings=sc.mpc,
        solver=make_solver(sc.solver_name, sc.solver_options),
        dt=sc.dt,
        seed=sc.seed,
        problem_hook=hook,
    )


# --- identity with the swarm controller ------------------------------------------------------


def test_swarm_equals_single_uav_controllers_exchanging_plans(paper):
    sc, K = paper, 10
    leader, des, hmax = slots(sc, K)
    seen_swarm, seen_nodes = [], []

    def hook_into(seen):
        return lambda p, meta: seen.append((meta["k"], meta["uav"], meta["part"], len(p.nbp)))

    swarm = swarm_controller(sc, hook_into(seen_swarm))
    nodes = [uav_controller(sc, i, hook_into(seen_nodes)) for i in range(sc.n_uav)]
    xs = sc.initial_states.copy()
    xn = sc.initial_states.copy()
    any_active = False
    bus = {}  # uav_id -> latest broadcast plan
    for k in range(K):
        ref = np.transpose(des[k : k + hmax + 1], (1, 0, 2))
        recs = swarm.step(k, xs, ref, leader[k])
        # the nodes: claims, agreement, then solve in rank order on the broadcast plans
        ranks = agree_priorities(
            [c.priority_claim(xn[i], ref[i], leader[k]) for i, c in enumerate(nodes)]
        )
        # every node hears every broadcast, newest last: this step's plans of the nodes
        # solved before it, and the previous step's plans of the others (restamped with their
        # current, lower rank), which it must ignore; the order of arrival must not matter
        mine = {}
        for i, rank in ranks.items():
            heard = [dataclasses.replace(p, priority=ranks[j]) for j, p in bus.items() if j != i]
            mine[i] = nodes[i].step(k, xn[i], ref[i], heard[::-1], priority=rank)
            bus[i] = nodes[i].neighbour_plan(mine[i], k)
        # section 3.3 computed here from the raw rules (independent of agree_priorities)
        acts = [[o.activation(xs[i], sc.mpc) for o in sc.obstacles] for i in range(sc.n_uav)]
        order = priority_order(
            np.array([threat_level(a, sc.obstacles) for a in acts]),
            np.linalg.norm(xs[:, POS] - leader[k, POS], axis=1),
            np.linalg.norm(xs[:, POS] - ref[:, 0, :3], axis=1),
        )
        assert [r.priority for r in recs] == [
            int(np.where(order == i)[0][0]) + 1 for i in range(sc.n_uav)
        ]
        for i, (a, b) in enumerate(zip(recs, [mine[i] for i in range(sc.n_uav)], strict=True)):
            assert np.array_equal(a.control, b.control), (k, i)
            assert np.array_equal(a.plan, b.plan) and np.array_equal(a.trajectory, b.trajectory)
            assert (a.priority, a.horizon, a.status, a.fallback, a.active) == (
                b.priority,
                b.horizon,
                b.status,
                b.fallback,
                b.active,
            )
            assert a.cost == b.cost and a.violation == b.violation
            any_active |= bool(a.active)
        xs = sc.model.step_batch(xs, np.array([r.control for r in recs]), sc.dt)
        xn = sc.model.step_batch(xn, np.array([mine[i].control for i in range(sc.n_uav)]), sc.dt)
    assert np.array_equal(xs, xn)
    assert seen_swarm == seen_nodes  # same subproblems, same order, same neighbour counts
    # the comparison covered obstacle terms and UAV-UAV rows
    assert any_active and any(n_nb > 0 for *_, n_nb in seen_swarm)
    assert len(seen_swarm) == K * sc.n_uav * 2  # semi-decoupled: xy and z per UAV and step


# --- priority agreement ----------------------------------------------------------------------


def test_agree_priorities_rules_in_order_and_ties_by_id():
    claims = [
        PriorityClaim(uav_id=0, threat=0, dist_leader=1.0, dist_slot=0.0),  # no threat
        PriorityClaim(uav_id=1, threat=3, dist_leader=50.0, dist_slot=9.0),  # sphere threat
        PriorityClaim(uav_id=2, threat=1, dist_leader=5.0, dist_slot=2.0),
        PriorityClaim(
            uav_id=3, threat=1, dist_leader=5.0, dist_slot=1.0
        ),  # rule 3 breaks the rule-2 tie
        PriorityClaim(uav_id=4, threat=1, dist_leader=5.0, dist_slot=1.0),  # tie: id 3 first
        PriorityClaim(uav_id=5, threat=1, dist_leader=4.0, dist_slot=30.0),  # rule 2 first
    ]
    expected = {1: 1, 5: 2, 3: 3, 4: 4, 2: 5, 0: 6}
    for perm in itertools.islice(itertools.permutations(claims), 0, 720, 37):
        ranks = agree_priorities(list(perm))
        assert ranks == expected
        assert list(ranks) == [1, 5, 3, 4, 2, 0]  # iteration in priority order


def test_agree_priorities_refuses_duplicate_ids():
    c = PriorityClaim(uav_id=2, threat=0, dist_leader=1.0, dist_slot=1.0)
    with pytest.raises(ValueError, match="claims: two claims have uav_id 2"):
        agree_priorities([c, c])


def test_priority_claim_from_state(paper):
    sc = paper
    leader, des, hmax = slots(sc, 1)
    ctrl = uav_controller(sc, 4)
    x = sc.initial_states[4]
    claim = ctrl.priority_claim(x, des[: hmax + 1, 4], leader[0])
    assert claim.uav_id == 4
    assert claim.dist_leader == pytest.approx(np.linalg.norm(x[POS] - leader[0, POS]))
    assert claim.dist_slot == pytest.approx(np.linalg.norm(x[POS] - des[0, 4, :3]))
    ranks = [type(o).threat_rank for o in sc.obstacles if o.activation(x, sc.mpc).detected]
    assert claim.threat == max(ranks, default=0)


# --- neighbour plans -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def one_uav(paper):
    """UAV 1 of the paper at k=0 and a neighbour plan sitting 3 m beside it."""
    sc = paper
    leader, des, hmax = slots(sc, 1)
    x = sc.initial_states[1]
    ref = des[: hmax + 1, 1]
    near = x[POS] + np.array([3.0, 0.0, 0.0]) + np.zeros((hmax + 1, 3))
    return sc, x, ref, near


def solve_recording(sc, x, ref, neighbours, priority, k=0):
    seen = []
    ctrl = uav_controller(sc, 1, lambda p, meta: seen.append(p.nbp.copy()))
    rec = ctrl.step(k, x, ref, neighbours, priority=priority)
    return rec, seen


def test_lower_priority_plans_are_ignored_higher_ones_avoided(one_uav):
    sc, x, ref, near = one_uav
    sc = dataclasses.replace(sc, mpc=dataclasses.replace(sc.mpc, lower_priority_rows=False))
    alone, seen_alone = solve_recording(sc, x, ref, [], priority=2)
    low, seen_low = solve_recording(sc, x, ref, [NeighbourPlan(0, near, 3)], priority=2)
    high, seen_high = solve_recording(sc, x, ref, [NeighbourPlan(0, near, 1)], priority=2)
    assert all(len(n) == 0 for n in seen_alone + seen_low)
    assert np.array_equal(low.plan, alone.plan) and low.cost == alone.cost
    assert all(len(n) == 1 for n in seen_high)
    # the plan over the safety horizon of the hard rows, max(N_p, N_s) + 1 samples
    ns = max(high.horizon, sc.mpc.safety_steps(sc.dt))
    held = np.repeat(near[-1:], max(ns + 1 - len(near), 0), axis=0)  # extended, at rest
    expected = np.vstack([near, held])[: ns + 1]
    np.testing.assert_array_equal(seen_high[0][0].reshape(ns + 1, 3), expected)
    assert high.cost != alone.cost  # the 3 m neighbour adds the eq. 19-20 terms


def test_lower_priority_plans_give_separation_rows_only(one_uav):
    """mpc.lower_priority_rows (default): a lower-priority plan is a hard separation row with
    its eq. 19-20 terms off."""
    sc, x, ref, near = one_uav
    seen = []
    ctrl = uav_controller(sc, 1, lambda p, meta: seen.append((p.nbp.copy(), p.nbf.copy())))
    ctrl.step(0, x, ref, [NeighbourPlan(0, near, 3)], priority=2)
    nbp, nbf = seen[0]
    assert len(nbp) == 1 and nbf[0, 0] == 0.0 and nbf[0, 1] == 1.0


def test_plan_from_an_earlier_sample_is_advanced(one_uav):
    sc, x, ref, near = one_uav
    older = np.vstack([near[:1] - [0.0, 5.0, 0.0], near])  # one sample earlier
    _, seen_now = solve_recording(sc, x, ref, [NeighbourPlan(0, near, 1, k=7)], 2, k=7)
    _, seen_old = solve_recording(sc, x, ref, [NeighbourPlan(0, older, 1, k=6)], 2, k=7)
    np.testing.assert_array_equal(seen_old[0], seen_now[0])


def test_short_plan_extrapolated_at_constant_velocity(one_uav):
    sc, x, ref, near = one_uav
    q = near[:2] + np.array([[0.0, 0.0, 0.0], [0.0, 7.0, 0.0]])  # 7 m per sample along y
    rec, seen = solve_recording(sc, x, ref, [NeighbourPlan(0, q, 1)], priority=2)
    ns = max(rec.horizon, sc.mpc.safety_steps(sc.dt))  # the hard rows' horizon
    got = seen[0][0].reshape(ns + 1, 3)
    expected = q[0] + np.arange(ns + 1)[:, None] * [0.0, 7.0, 0.0]
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_plans_of_different_lengths_are_each_extended_as_if_alone(one_uav):
    # a swarm passes plans of two lengths (this step's and the previous step's); given
    # together, each is cut or extrapolated exactly as when it is the only plan
    sc, x, ref, near = one_uav
    moving = near[:2] + np.array([[-6.0, 0.0, 0.0], [-6.0, 7.0, 0.0]])
    plans = [
        NeighbourPlan(0, near, 1),
        NeighbourPlan(2, moving, 2),
        NeighbourPlan(3, near[:1] + [0.0, 4.0, 0.0], 3),
    ]
    _, together = solve_recording(sc, x, ref, plans, priority=4)
    assert len(together[0]) == 3
    for j, nb in enumerate(plans):
        _, alone = solve_recording(sc, x, ref, [dataclasses.replace(nb, priority=1)], 4)
        np.testing.assert_array_equal(together[0][j], alone[0][0])


# --- input validation ------------------------------------------------------------------------


def swarm_args(sc):
    leader, des, hmax = slots(sc, 1)
    return sc.initial_states.copy(), np.transpose(des[: hmax + 1], (1, 0, 2)).copy(), leader[0]


def _bad_states_shape(x, r, lead):
    return x[:, :5], r, lead


def _nan_state(x, r, lead):
    x[2, 3] = np.nan
    return x, r, lead


def _short_reference(x, r, lead):
    return x, r[:, :3], lead


def _inf_reference(x, r, lead):
    r[3, 1, 0] = np.inf
    return x, r, lead


def _reference_per_uav_missing(x, r, lead):
    return x, r[:5], lead


def _nan_leader(x, r, lead):
    return x, r, np.where(np.arange(6) == 1, np.nan, lead)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (_bad_states_shape, r"^states: must have shape \(n_uav, 6\), got \(6, 5\)$"),
        (_nan_state, r"^states\[2\]: contains NaN$"),
        (_short_reference, r"^reference: must have shape \(6, 7, 4\) .*got \(6, 3, 4\)$"),
        (_inf_reference, r"^reference\[3\]: contains inf$"),
        (_reference_per_uav_missing, r"^reference: must have shape \(6, 7, 4\), got \(5, 7, 4\)$"),
        (_nan_leader, r"^leader_state: contains NaN \(component 1\)$"),
    ],
)
def test_swarm_step_rejects_bad_input(paper, mutate, message):
    ctrl = swarm_controller(paper)
    with pytest.raises(ConfigurationError, match=message) as err:
        ctrl.step(0, *mutate(*swarm_args(paper)))
    assert isinstance(err.value, ValueError)


def test_swarm_step_rejects_transposed_states(paper):
    x, r, lead = swarm_args(paper)
    with pytest.raises(ValueError, match=r"states: must have shape \(n_uav, 6\), got \(6, 5\)"):
        swarm_controller(paper).step(0, x[:5].T, r, lead)


NEAR = np.zeros((7, 3))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"k": -1}, r"^k: must be an integer >= 0, got -1$"),
        ({"k": 1.5}, r"^k: must be an integer >= 0, got 1.5$"),
        ({"priority": 0}, r"^priority: must be an integer >= 1, got 0$"),
        ({"state": np.zeros(5)}, r"^state: must have shape \(6,\), got \(5,\)$"),
        ({"state": np.zeros((1, 6))}, r"^state: must have shape \(6,\), got \(1, 6\)$"),
        ({"state": [0, 0, 10, 0, np.nan, 0]}, r"^state: contains NaN \(component 4\)$"),
        ({"reference": np.zeros((3, 4))}, r"^reference: must have shape \(7, 4\) .*got \(3, 4\)"),
        ({"reference": np.zeros((7, 3))}, r"^reference: must have shape \(7, 4\), got \(7, 3\)$"),
        ({"reference": "abc"}, r"^reference: must be a float array of shape \(7, 4\), got str$"),
        ({"nb": [(0, NEAR, 1)]}, r"^neighbours\[0\]: must be a NeighbourPlan, got tuple$"),
        (
            {"nb": [NeighbourPlan(0, np.zeros(4), 1)]},
            r"^neighbours\[0\]\.positions: must have shape \(m, 3\), got \(4,\)$",
        ),
        (
            {
                "nb": [
                    NeighbourPlan(0, NEAR, 1),
                    NeighbourPlan(2, np.where(NEAR == 0, np.nan, 0), 3),
                ]
            },
            r"^neighbours\[1\]\.positions\[0\]: contains NaN$",
        ),
        (
            {"nb": [NeighbourPlan(0, np.zeros((0, 3)), 1)]},
            r"^neighbours\[0\]\.positions: must have shape \(m, 3\) with m >= 1, got \(0, 3\)$",
        ),
        (
            {"nb": [NeighbourPlan(1, NEAR, 1)]},
            r"^neighbours\[0\]\.uav_id: is 1, this UAV's own id$",
        ),
        (
            {"nb": [NeighbourPlan(0, NEAR, 1), NeighbourPlan(0, NEAR, 3)]},
            r"^neighbours\[1\]\.uav_id: is 0, an id given twice$",
        ),
        ({"nb": [NeighbourPlan(0, NEAR, 2)]}, r"^neighbours\[0\]\.priority: is 2, the same rank"),
        (
            {"nb": [NeighbourPlan(0, NEAR, 1), NeighbourPlan(3, NEAR, 1)]},
            r"^neighbours\[1\]\.priority: is 1, the rank of neighbours\[0\] too",
        ),
        (
            {"nb": [NeighbourPlan(0, NEAR, 0)]},
            r"^neighbours\[0\]\.priority: must be an integer >= 1, got 0$",
        ),
        (
            {"k": 10, "nb": [NeighbourPlan(0, NEAR, 1, k=3)]},
            r"^neighbours\[0\]\.k: is 3: a plan of 7 positions from sample 3 does not cover",
        ),
        ({"k": 2, "nb": [NeighbourPlan(0, NEAR, 1, k=4)]}, r"^neighbours\[0\]\.k: is 4"),
    ],
)
def test_uav_step_rejects_bad_input(paper, kwargs, message):
    sc = paper
    leader, des, hmax = slots(sc, 1)
    args = {
        "k": 0,
        "state": sc.initial_states[1],
        "reference": des[: hmax + 1, 1],
        "nb": [],
        "priority": 2,
    }
    args.update(kwargs)
    ctrl = uav_controller(sc, 1)
    with pytest.raises(ConfigurationError, match=message):
        ctrl.step(
            args["k"], args["state"], args["reference"], args["nb"], priority=args["priority"]
        )


def test_priority_claim_rejects_bad_input(paper):
    sc = paper
    leader, des, hmax = slots(sc, 1)
    ctrl = uav_controller(sc, 0)
    with pytest.raises(ValueError, match=r"^leader_state: must have shape \(6,\), got \(3,\)$"):
        ctrl.priority_claim(sc.initial_states[0], des[: hmax + 1, 0], leader[0, :3])
    with pytest.raises(ValueError, match=r"^state: contains inf \(component 0\)$"):
        ctrl.priority_claim(np.full(6, np.inf), des[: hmax + 1, 0], leader[0])


def test_uav_id_must_be_a_non_negative_integer(paper):
    with pytest.raises(ValueError, match=r"^uav_id: must be an integer >= 0, got -2$"):
        uav_controller(paper, -2)


# --- the example ------------------------------------------------------------------------------


def load_example(monkeypatch):
    spec = importlib.util.spec_from_file_location("distributed_uav_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


def test_distributed_example_runs_and_matches_the_swarm(paper, monkeypatch, capsys):
    example = load_example(monkeypatch)
    K, n = 4, 3
    run = example.main(n_steps=K, n_uav=n, print_every=1)
    out = capsys.readouterr().out
    assert run.controls.shape == (K, n, 3) and np.all(np.isfinite(run.controls))
    assert np.all(np.isfinite(run.states))
    # the broadcast-only nodes fly exactly what the swarm controller flies for these 3 UAVs
    sc = paper
    leader, des, hmax = slots(sc, K, n)
    swarm = swarm_controller(sc)
    x = sc.initial_states[:n].copy()
    for k in range(K):
        recs = swarm.step(k, x, np.transpose(des[k : k + hmax + 1], (1, 0, 2)), leader[k])
        x = sc.model.step_batch(x, np.array([r.control for r in recs]), sc.dt)
        np.testing.assert_array_equal(run.states[k + 1], x)
    p = run.states[..., POS]
    d = min(np.linalg.norm(p[:, a] - p[:, b], axis=1).min() for a in range(n) for b in range(a))
    assert run.min_separation == pytest.approx(d) and d >= 2 * sc.mpc.protection_radius
    assert f"min separation {d:.2f} m" in out
    lines = out.splitlines()
    assert lines[0].split() == ["t", "[s]", "uav", "x", "[m]", "y", "[m]", "z", "[m]", "status"]
    rows = [ln.split() for ln in lines[1:-1]]
    assert len(rows) == K * n  # print_every=1: every node at every step
    for (t, uav, px, py, pz, status), (k, i) in zip(
        rows, itertools.product(range(K), range(n)), strict=True
    ):
        assert (float(t), int(uav), status) == (k * sc.dt, i + 1, run.status[k][i])
        np.testing.assert_allclose([float(px), float(py), float(pz)], p[k, i], atol=0.006)


def test_distributed_example_refuses_too_many_uavs(monkeypatch):
    example = load_example(monkeypatch)
    with pytest.raises(ValueError, match="n_uav must be in 1 .. 6"):
        example.main(n_steps=1, n_uav=7)


def test_neighbour_plan_is_the_broadcast_of_the_record(one_uav):
    sc, x, ref, _ = one_uav
    ctrl = uav_controller(sc, 1)
    rec = ctrl.step(3, x, ref, [], priority=4)
    msg = ctrl.neighbour_plan(rec, 3)
    assert (msg.uav_id, msg.priority, msg.k) == (1, 4, 3)
    np.testing.assert_array_equal(msg.positions, rec.trajectory[:, POS])

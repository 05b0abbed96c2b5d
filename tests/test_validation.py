"""Same-instance validation: recorded instances, re-solves, gaps, the hybrid solver."""

from __future__ import annotations

import csv
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.validation.instances import (
    PHASES,
    classify,
    load_instances,
    record_instances,
    save_instances,
)
from swarmpc.validation.same_instance import REFERENCE, compare, replay_solver, summarise

pytestmark = pytest.mark.long(seconds=25)

DURATION = 6.0  # s: 12 steps of the paper scenario


@pytest.fixture(scope="module")
def recorded():
    sc = load_scenario(None, overrides=[f"scenario.duration_s={DURATION}"])
    insts, run = record_instances(sc, every=3)
    return sc, insts, run


def _time_free(rows):
    return [{k: v for k, v in r.items() if k != "time_ms"} for r in rows]


def test_every_step_and_subproblem_is_recorded(recorded):
    sc, insts, run = recorded
    steps = [k for k in range(run.steps_done) if k % 3 == 0]
    # semi-decoupled (the apcmpio default): an xy and a z subproblem per UAV and kept step
    assert len(insts) == len(steps) * sc.n_uav * 2
    assert [i.index for i in insts] == list(range(len(insts)))
    assert sorted({i.k for i in insts}) == steps
    assert {i.part for i in insts} == {"xy", "z"}
    # the instance holds the state the UAV had at k
    for inst in insts:
        np.testing.assert_array_equal(inst.problem.x0, run.states[inst.k, inst.uav])


def test_phase_rule():
    sc = load_scenario(None, overrides=[f"scenario.duration_s={DURATION}"])
    change = sc.formation.change_times[0]

    class P:  # the attributes classify reads
        horizon, dt = 6, 0.5
        oxy = np.zeros((0, 4))
        oz = np.zeros((0, 3))

    assert classify(P, change - 3.0 - 0.01, [change], 10.0) == "open flight"
    assert classify(P, change - 3.0, [change], 10.0) == "formation change"
    assert classify(P, change + 10.0, [change], 10.0) == "formation change"
    assert classify(P, change + 10.01, [change], 10.0) == "open flight"
    P.oz = np.ones((1, 3))
    assert classify(P, change, [change], 10.0) == "obstacle nearby"
    assert set(PHASES) == {"open flight", "obstacle nearby", "formation change"}


def test_saved_instances_read_back_to_the_same_problem(recorded, tmp_path):
    _, insts, _ = recorded
    path = save_instances(insts[:5], tmp_path / "inst.pkl")
    back = load_instances(path)
    for a, b in zip(insts[:5], back, strict=True):
        ea, eb = a.problem.evaluate(a.warm_start), b.problem.evaluate(b.warm_start)
        assert ea.cost == eb.cost and ea.violation == eb.violation
    (tmp_path / "bad.pkl").write_bytes(pickle.dumps({"version": 99}))
    with pytest.raises(ConfigurationError, match="not a swarmpc instance file"):
        load_instances(tmp_path / "bad.pkl")
    with pytest.raises(ConfigurationError, match="no such instance file"):
        load_instances(tmp_path / "missing.pkl")


def test_bad_every_is_a_configuration_error():
    sc = load_scenario(None, overrides=["scenario.duration_s=1.0"])
    with pytest.raises(ConfigurationError, match="every: must be an integer >= 1"):
        record_instances(sc, every=0)


@pytest.fixture(scope="module")
def compared(recorded):
    """Every 12th recorded instance re-solved by APCMPIO, IPOPT and the multi-start reference."""
    _, insts, _ = recorded
    sub = insts[:: max(1, len(insts) // 12)]
    return sub, compare(sub, ["apcmpio", "ipopt"])


def test_gaps_against_the_multistart_ipopt_reference(compared):
    sub, rows = compared
    assert len(rows) == 3 * len(sub)
    for inst in sub:
        mine = {r["solver"]: r for r in rows if r["instance"] == inst.index}
        ref = mine[REFERENCE]
        # the reference's figures are the shared definition's (recomputed here)
        assert ref["best_cost"] <= min(r["cost"] for r in mine.values() if r["feasible"]) + 1e-12
        for r in mine.values():
            if r["feasible"]:
                assert r["gap"] >= -1e-12
        # whenever APCMPIO finds a feasible plan, IPOPT's multi-start reference does too
        if mine["apcmpio"]["feasible"]:
            assert ref["feasible"]
    summary = summarise(rows)
    assert summary["instances"] == len(sub)
    gaps = [r["gap"] for r in rows if r["solver"] == "apcmpio" and np.isfinite(r["gap"])]
    assert summary["apcmpio"]["gap_median"] == pytest.approx(float(np.median(gaps)))
    assert summary["apcmpio"]["gap_max"] == pytest.approx(max(gaps))
    # APCMPIO is within a few percent of the optimum on the median instance
    assert summary["apcmpio"]["gap_median"] < 0.05


def test_the_fixed_cost_part_does_not_move_with_the_free_controls(recorded):
    # a semi-decoupled subproblem leaves the other part of eqs. 21-22 to its fixed
    # controls: J_z for xy, J_xy for z, whatever the free controls are
    _, insts, _ = recorded
    rng = np.random.default_rng(5)
    picked = [i for part in ("xy", "z") for i in [j for j in insts if j.part == part][:10]]
    parts = set()
    for inst in picked:
        p = inst.problem
        free = set(int(i) for i in p.free)
        parts.add(inst.part)
        base = p.evaluate(inst.warm_start)
        for _ in range(4):
            U = p.decode(rng.random(p.n_free))
            ev = p.evaluate(U)
            if free == {0, 1}:  # xy free: J_z fixed
                assert ev.cost_z == pytest.approx(base.cost_z, rel=1e-12, abs=1e-12)
                assert p.fixed_cost(ev) == ev.cost_z
            elif free == {2}:  # z free: J_xy fixed
                assert ev.cost_xy == pytest.approx(base.cost_xy, rel=1e-12, abs=1e-12)
                assert p.fixed_cost(ev) == ev.cost_xy
            else:
                assert p.fixed_cost(ev) == 0.0
    assert len(parts) >= 2


def test_gap_is_measured_against_the_free_part(compared):
    _, rows = compared
    for r in rows:
        if not np.isfinite(r["gap"]):
            continue
        mine = [o for o in rows if o["instance"] == r["instance"] and o["feasible"]]
        best = min(mine, key=lambda o: o["cost"])
        free = best["cost"] - best["fixed_cost"]
        assert r["gap"] == pytest.approx((r["cost"] - best["cost"]) / max(abs(free), 1e-6))
        assert r["gap_total"] == pytest.approx(
            (r["cost"] - best["cost"]) / max(abs(best["cost"]), 1e-6)
        )
    summary = summarise(rows)
    assert summary["gap_denominator"] == "free"
    for name in ("apcmpio", "ipopt"):
        assert summary[name]["n_gaps"] == sum(
            1 for r in rows if r["solver"] == name and np.isfinite(r["gap"])
        )


def test_same_rows_in_a_process_pool_as_in_process(recorded):
    _, insts, _ = recorded
    sub = insts[:4]
    here = compare(sub, ["apcmpio", "pso"], seed=3)
    again = compare(sub, ["apcmpio", "pso"], seed=3)
    assert _time_free(here) == _time_free(again)
    with ProcessPoolExecutor(max_workers=2) as pool:
        there = compare(sub, ["apcmpio", "pso"], seed=3, executor=pool, chunksize=2)
    assert _time_free(here) == _time_free(there)


def test_hybrid_is_never_worse_than_its_apcmpio_stage(recorded):
    _, insts, _ = recorded
    hybrid, apc = replay_solver("apcmpio+ipopt"), replay_solver("apcmpio")
    improved = 0
    for inst in insts[::5]:
        a = apc.solve(inst.problem, inst.warm_start, np.random.default_rng(7))
        h = hybrid.solve(inst.problem, inst.warm_start, np.random.default_rng(7))
        assert np.all(np.isfinite(h.U))
        if a.feasible:
            assert h.feasible
            assert h.fun <= a.fun + 1e-12
            improved += h.fun < a.fun - 1e-9
        # the reported cost is the shared definition's cost of the returned plan
        assert h.fun == pytest.approx(inst.problem.evaluate(h.U).cost, rel=1e-12)
    assert improved >= 1  # IPOPT's polish lowers the cost somewhere


def test_hybrid_rejects_unknown_stage_options():
    from swarmpc.framework.control.simulator import make_solver

    with pytest.raises(ConfigurationError, match="solver.options.ipopt"):
        make_solver("apcmpio+ipopt", {"ipopt": {"max_iterations": 3}})
    with pytest.raises(ConfigurationError, match="solver.options.apcmpio"):
        make_solver("apcmpio+ipopt", {"apcmpio": 5})


def test_the_scenarios_solver_options_reach_the_replayed_instances(recorded, tmp_path):
    """A scenario that tunes its solver (``[solver.options]``) is validated with those
    options on the recorded instances too, as in its closed loop; the other solvers keep
    their defaults."""
    from swarmpc.solvers.pio_family import APCMPIO
    from swarmpc.validation import validate

    _, insts, _ = recorded
    sub = insts[:2]
    tuned = {"apcmpio": {"population": 12, "iterations_phase1": 8}}
    rows = compare(sub, ["apcmpio", "pso"], options=tuned)
    default = compare(sub, ["apcmpio", "pso"])
    for inst in sub:
        mine = {r["solver"]: r for r in rows if r["instance"] == inst.index}
        plain = {r["solver"]: r for r in default if r["instance"] == inst.index}
        direct = APCMPIO(population=12, iterations_phase1=8).solve(
            inst.problem, inst.warm_start, np.random.default_rng([0, inst.index, 0])
        )
        assert mine["apcmpio"]["cost"] == direct.fun
        assert _time_free([mine["pso"]]) == _time_free([plain["pso"]])
    assert [r["cost"] for r in rows if r["solver"] == "apcmpio"] != [
        r["cost"] for r in default if r["solver"] == "apcmpio"
    ]
    # and through the campaign (rows on N_p only, to keep its IPOPT reference cheap): the
    # scenario's options are the ones its instances are solved with
    sc = load_scenario(
        None,
        [
            "scenario.duration_s=0.5",
            "mpc.safety_horizon=0",
            "solver.options.population=12",
            "solver.options.iterations_phase1=8",
        ],
    )
    validate(sc, solvers=["apcmpio"], every=1, closed_loop=False, out=tmp_path)
    with open(tmp_path / "instances.csv", newline="") as fh:
        got = [float(r["cost"]) for r in csv.DictReader(fh) if r["solver"] == "apcmpio"]
    again, _ = record_instances(sc, every=1)
    solver = APCMPIO(population=12, iterations_phase1=8)
    want = [
        solver.solve(i.problem, i.warm_start, np.random.default_rng([0, i.index, 0])).fun
        for i in again
    ]
    assert got == want

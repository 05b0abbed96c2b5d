"""Neighbour / obstacle culling and concurrent solving leave the closed loop unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpc.framework.control import uav_controller
from swarmpc.framework.control.controller import SwarmController
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.generator import generate_scenario
from swarmpc.framework.io.scenario import load_scenario, scenario_from_dict

FIELDS = ("states", "controls", "horizon", "priority", "cost", "violation")


def _run(sc, steps, **kw):
    sizes: list[tuple[int, int]] = []

    def hook(problem, meta):
        sizes.append((len(problem.nbp), len(problem.clearance_kinds)))

    def stop(k, _res):
        if k + 1 >= steps:
            raise KeyboardInterrupt

    res = simulate(sc, on_step=stop, problem_hook=hook, **kw)
    assert res.steps_done == steps
    return res, sizes


def _same(a, b):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert a.status == b.status and a.fallback == b.fallback and a.active == b.active


def test_culling_changes_nothing_but_the_problem_size(monkeypatch):
    # the paper's start: all six UAVs close together, near jungle area 1 and other obstacles
    sc = load_scenario(None)
    culled, n_culled = _run(sc, 6)
    # no culling at all: every UAV "could reach" everything
    monkeypatch.setattr(uav_controller, "max_step_displacement", lambda model, dt: 1.0e6)
    full, n_full = _run(sc, 6)
    _same(culled, full)
    assert len(n_culled) == len(n_full)
    # culling did remove rows (obstacles far away), never added any
    assert all(c[0] <= f[0] and c[1] <= f[1] for c, f in zip(n_culled, n_full, strict=True))
    assert sum(f[1] - c[1] for c, f in zip(n_culled, n_full, strict=True)) > 0


def test_spread_swarm_culls_far_neighbours_and_matches_unculled(monkeypatch):
    # 8 UAVs on a 60 m lattice: only the nearest neighbours can interact within a horizon
    sc = scenario_from_dict(generate_scenario(8, 0, seed=2, slot_spacing_m=60.0))
    culled, n_culled = _run(sc, 4)
    monkeypatch.setattr(uav_controller, "max_step_displacement", lambda model, dt: 1.0e6)
    full, n_full = _run(sc, 4)
    _same(culled, full)
    assert sum(f[0] - c[0] for c, f in zip(n_culled, n_full, strict=True)) > 0


def test_dependencies_equal_a_brute_force_search():
    # a lattice wide enough that some UAVs are farther apart than the interaction radius
    # (2 x the reach over the 9 s safety horizon + the activation distance, ~290 m)
    sc = scenario_from_dict(generate_scenario(40, 0, seed=3, slot_spacing_m=60.0))
    from swarmpc.framework.control.simulator import make_solver

    ctrl = SwarmController(
        model=sc.model,
        obstacles=sc.obstacles,
        settings=sc.mpc,
        solver=make_solver("apcmpio"),
        dt=sc.dt,
    )
    states = sc.initial_states
    rng = np.random.default_rng(0)
    ranks = {int(i): r + 1 for r, i in enumerate(rng.permutation(len(states)))}
    ranks = dict(sorted(ranks.items(), key=lambda t: t[1]))
    deps, below = ctrl._dependencies(states, ranks, ctrl.uav(0))
    u = ctrl.uav(0)
    radius = 2 * u.reach + u.interaction_distance
    pos = states[:, [0, 1, 4]]
    for i in ranks:
        brute = [
            j
            for j in ranks
            if ranks[j] < ranks[i] and np.linalg.norm(pos[i] - pos[j]) <= radius + 1e-9
        ]
        assert deps[i] == brute  # highest priority first
        lower = [
            j
            for j in ranks
            if ranks[j] > ranks[i] and np.linalg.norm(pos[i] - pos[j]) <= radius + 1e-9
        ]
        assert below[i] == sorted(lower)
    # the 60 m lattice leaves some UAVs independent of each other
    assert any(len(deps[i]) < ranks[i] - 1 for i in ranks)


def test_two_workers_give_the_identical_run():
    sc = scenario_from_dict(generate_scenario(10, 2, seed=4, slot_spacing_m=60.0))
    one, _ = _run(sc, 4)
    two, _ = _run(sc, 4, workers=2)
    _same(one, two)


def test_bad_worker_count_is_a_clear_error():
    sc = load_scenario(None, overrides=["scenario.duration_s=1"])
    with pytest.raises(ConfigurationError, match="workers: must be an integer >= 1, got 0"):
        simulate(sc, workers=0)

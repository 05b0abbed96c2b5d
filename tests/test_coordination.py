"""``mpc.coordination = "synchronous"``: every UAV of a step against the previous plans."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmpc.framework.analysis.verify import flight_checks
from swarmpc.framework.control import uav_controller
from swarmpc.framework.control.controller import SwarmController
from swarmpc.framework.control.simulator import make_solver, simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.framework.mission.faults import FaultSettings

STEPS = 8
FIELDS = ("states", "controls", "horizon", "priority", "cost", "violation")


def _scenario(coordination: str, *extra: str):
    return load_scenario(
        None, ["scenario.duration_s=4", f"mpc.coordination={coordination}", *extra]
    )


def _run(sc, workers=1, steps=STEPS):
    def stop(k, _res):
        if k + 1 >= steps:
            raise KeyboardInterrupt

    res = simulate(sc, on_step=stop, workers=workers)
    assert res.steps_done == steps
    return res


@pytest.fixture(scope="module")
def sync_runs():
    sc = _scenario("synchronous")
    return _run(sc, workers=1), _run(sc, workers=2)


def test_synchronous_is_identical_with_one_or_two_workers(sync_runs):
    one, two = sync_runs
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(one, f), getattr(two, f), err_msg=f)
    assert one.status == two.status and one.fallback == two.fallback


def test_synchronous_differs_from_sequential_and_stays_safe(sync_runs):
    one, _ = sync_runs
    seq = _run(_scenario("sequential"))
    # step 0 is sequential in both modes (no plan broadcast yet); from step 1 on the
    # UAVs below the first see older plans, so their controls differ
    np.testing.assert_array_equal(one.controls[0], seq.controls[0])
    assert not np.array_equal(one.controls[1:], seq.controls[1:])
    # verify's continuous checks on the true states of the steps flown
    n = one.steps_done
    checks, _ = flight_checks(
        one.scenario, one.times[: n + 1], one.states[: n + 1], one.controls[:n]
    )
    failed = [c.summary for c in checks if not c.passed]
    assert not failed, failed


def test_neighbours_are_the_previous_plans_with_the_one_step_margin(monkeypatch):
    sc = _scenario("synchronous")
    seen: list[tuple[int, int, int, list]] = []  # (k, uav, rank, neighbour plans)
    made: dict[tuple[int, int], np.ndarray] = {}  # (k, uav) -> broadcast positions
    step, plan_of = uav_controller.UAVController.step, uav_controller.UAVController.neighbour_plan

    def spy_step(self, k, state, reference, neighbours=(), *, priority=1):
        seen.append((k, self.uav_id, priority, list(neighbours)))
        rec = step(self, k, state, reference, neighbours, priority=priority)
        made[(k, self.uav_id)] = plan_of(self, rec).positions
        return rec

    monkeypatch.setattr(uav_controller.UAVController, "step", spy_step)
    _run(sc, steps=4)
    rule = FaultSettings().margin_rule(sc.model, sc.dt)
    checked = 0
    for k, i, rank, nbs in seen:
        if k == 0:
            continue
        assert nbs, f"UAV {i} at step {k} saw no neighbour in the tight paper formation"
        for nb in nbs:
            # the plan broadcast at k - 1, stamped with that sample, never one made at k
            assert nb.k == k - 1
            np.testing.assert_array_equal(nb.positions, made[(k - 1, nb.uav_id)])
            if nb.priority < rank:  # higher priority: 2 R^p + the one-step stale margin
                expected = rule.margin(nb.positions, 1)
                assert nb.margin == pytest.approx(expected, abs=0.0)
                assert nb.margin >= 1.5  # eq. 3's reachable deviation in one step alone
            else:  # lower priority: hard rows at 2 R^p only
                assert nb.margin == 0.0
            checked += 1
    assert checked > 20


def test_sequential_is_the_default():
    assert load_scenario(None).mpc.coordination == "sequential"


def test_unknown_coordination_names_the_key_and_the_choices():
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(None, ["mpc.coordination=parallel"])
    msg = str(exc.value)
    assert "mpc.coordination" in msg and "sequential" in msg and "synchronous" in msg


def test_synchronous_with_faults_is_refused():
    sc = _scenario("synchronous", "faults.delay_steps=2")
    with pytest.raises(ConfigurationError, match=r"mpc\.coordination.*\[faults\]"):
        _run(sc, steps=1)


class _NoBoundModel:
    """The paper model without the one-step stale-plan bound (a plugin that keeps the
    declared default of ``MotionModel.velocity_change_bounds``: None)."""

    def __init__(self, model):
        self._model = model

    def velocity_change_bounds(self):
        return None

    def __getattr__(self, name):
        return getattr(self._model, name)


def test_synchronous_needs_the_models_stale_plan_bound():
    sc = _scenario("synchronous")
    with pytest.raises(ConfigurationError, match=r"mpc\.coordination.*velocity_change_bounds"):
        SwarmController(
            model=_NoBoundModel(sc.model),
            obstacles=sc.obstacles,
            settings=dataclasses.replace(sc.mpc),
            solver=make_solver("apcmpio"),
            dt=sc.dt,
        )

"""The shifted previous plan is clipped into eq. 5's admissible box before it is used
(``mpc.warm_start_projection``): from a measured state that differs from the predicted one,
the fixed altitude commands of the semi-decoupled xy subproblem would otherwise break eq. 5's
rate rows, which no xy control can repair."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmpc.framework.control.simulator import make_solver
from swarmpc.framework.control.uav_controller import UAVController, admissible_rollout
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario


@pytest.fixture(scope="module")
def paper():
    return load_scenario("paper")


def _climb_reference(x0, n, climb=20.0):
    s = np.arange(n + 1) * 5.0
    return np.column_stack(
        [np.full(n + 1, x0[0]), x0[1] + s, np.full(n + 1, x0[4] + climb), np.zeros(n + 1)]
    )


def test_projected_plan_keeps_every_model_row_and_leaves_an_admissible_plan_alone(paper):
    model, dt = paper.model, paper.dt
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    wild = np.array([[25.0, 1.0, 40.0], [2.0, -1.0, -30.0], [10.0, 0.0, 10.0]])
    U = admissible_rollout(model, x0, wild, dt)
    x = x0
    for u in U:
        xn = model.step_batch(x, u, dt)
        assert np.all(model.step_rows(x, xn, u, dt) <= 1e-9)
        x = xn
    # an admissible plan is returned as it is
    np.testing.assert_array_equal(admissible_rollout(model, x0, U, dt), U)


@pytest.mark.parametrize("projection", [True, False])
def test_xy_subproblem_from_a_measured_altitude_off_the_plan(paper, projection):
    # the paper's order (xy first, against the shifted altitude commands); with z first
    # the altitude commands are free in the first subproblem
    settings = dataclasses.replace(paper.mpc, warm_start_projection=projection, semi_order="xy_z")
    ctrl = UAVController(
        uav_id=0,
        model=paper.model,
        obstacles=[],
        settings=settings,
        solver=make_solver("apcmpio"),
        dt=paper.dt,
        seed=paper.seed,
    )
    n = max(settings.horizon_long, settings.horizon_short)
    x0 = np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])
    rec0 = ctrl.step(0, x0, _climb_reference(x0, n))
    assert rec0.feasible
    # the next state as measured: the predicted one, 0.8 m lower (the bound E of a 0.2 m
    # position noise); the plan climbs at the top of the box, so its shifted altitude
    # commands now ask for more than dlambda_max
    x1 = np.array(rec0.trajectory[1], dtype=float)
    x1[4] -= 0.8
    rec1 = ctrl.step(1, x1, _climb_reference(x1, n))
    rxy = rec1.results[0]
    assert rec1.feasible  # the z subproblem repairs it either way
    if projection:
        assert rxy.feasible and rec1.status == "ok"
    else:
        assert not rxy.feasible and rec1.status.startswith("recovered:")


def test_warm_start_projection_must_be_a_boolean(paper):
    with pytest.raises(ConfigurationError, match="mpc.warm_start_projection"):
        dataclasses.replace(paper.mpc, warm_start_projection="yes")

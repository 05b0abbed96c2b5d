"""``mpc.semi_order``: the order of the semi-decoupled subproblems (section 4.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from swarmpc.framework.control.uav_controller import UAVController
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.protocols import Activation
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.solvers.pio_family import APCMPIO

LEAP = Activation(within_detection=True, ray_distance=0.0, z_term=(20.0, 1.0), mode="leap")
OFF = Activation(within_detection=False, ray_distance=50.0)


def controller(order: str, hook=None) -> UAVController:
    sc = load_scenario(None)
    settings = dataclasses.replace(sc.mpc, semi_order=order, decoupling="semi")
    return UAVController(
        uav_id=0,
        model=sc.model,
        obstacles=sc.obstacles,
        settings=settings,
        solver=APCMPIO(),
        dt=sc.dt,
        problem_hook=hook,
    )


@pytest.mark.parametrize(
    "order, acts, parts",
    [
        ("xy_z", [LEAP], ["xy", "z"]),
        ("z_xy", [OFF], ["z", "xy"]),
        ("leap_z_first", [OFF], ["xy", "z"]),
        ("leap_z_first", [OFF, LEAP], ["z", "xy"]),
        ("xy_z_xy", [OFF], ["xy", "z", "xy"]),
    ],
)
def test_the_order_of_the_subproblems(order, acts, parts):
    seq = controller(order)._semi_sequence(acts)
    assert [p for p, _ in seq] == parts
    # the paper's model: v and psi commands in the xy cost, the altitude command in z
    assert {p: free for p, free in seq} == {"xy": (0, 1), "z": (2,)}


def test_a_second_xy_pass_is_solved_with_the_new_altitude_commands():
    seen = []
    ctrl = controller("xy_z_xy", hook=lambda p, meta: seen.append((meta["part"], meta)))
    sc = load_scenario(None)
    x0 = sc.initial_states[0]
    ref = np.array([[x0[0], x0[1] + 5.0 * s, x0[4], x0[3]] for s in range(ctrl.max_horizon + 1)])
    rec = ctrl.step(0, x0, ref)
    assert [p for p, _ in seen] == ["xy", "z", "xy"]
    assert len(rec.results) == 3
    # the third subproblem starts from the z solve's plan: its altitude commands are fixed
    assert np.allclose(seen[2][1]["warm_start"][:, 2], rec.results[1].U[:, 2])


def test_an_unknown_order_is_refused_with_the_choices():
    with pytest.raises(ConfigurationError) as err:
        MPCSettings(semi_order="zx")
    assert str(err.value) == (
        "mpc.semi_order: must be one of 'xy_z', 'z_xy', 'leap_z_first', 'xy_z_xy', got 'zx'; "
        "did you mean 'z_xy'?"
    )

"""Small, fixed MPC instances for contract tests of solver plugins (`check_solver`)."""

from __future__ import annotations

import numpy as np

from swarmpc.framework.core.problem import MPCProblem, cost_weights
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.models.semi_decoupled import SemiDecoupledModel
from swarmpc.obstacles.cylinder import Cylinder


def contract_problems() -> list[MPCProblem]:
    """Three instances of the paper's setting: open flight (xy subproblem), next to a finite
    cylinder with a higher-priority neighbour (coupled), and the z subproblem above jungle
    area 1 (the paper's start, inside the protection envelope)."""
    model = SemiDecoupledModel()
    s = MPCSettings()
    w = cost_weights(s, SemiDecoupledModel)
    tp = np.array([s.r_obs_xy, s.protection_radius, s.barrier_epsilon, s.r_uav_xy, s.r_uav_z])
    kinds = (Cylinder,)
    out = []

    def ref_line(x0, n, psi):
        t = np.arange(n + 1) * 0.5
        return np.column_stack(
            [
                x0[0] + 10 * t * np.sin(psi) + 2,
                x0[1] + 10 * t * np.cos(psi),
                np.full(n + 1, 12.0),
                np.full(n + 1, psi),
            ]
        )

    x0 = np.array([0.0, 0.0, 10.0, np.radians(100), 10.0, 0.0])
    out.append(
        MPCProblem(
            model=model,
            dt=0.5,
            x0=x0,
            ref=ref_line(x0, 6, np.radians(100)),
            horizon=6,
            control_horizon=3,
            free=(0, 1),
            ufix=np.tile(model.hold_control(x0), (3, 1)),
            weights=w,
            term_params=tp,
            kind_table=kinds,
        )
    )
    cyl = Cylinder(name="mountain", x=60.0, y=0.0, radius=30.0, height=30.0)
    x1 = np.array([0.0, 0.0, 10.0, np.radians(90), 20.0, 0.0])
    nb = np.array([[[5.0 * i, 8.0, 20.0] for i in range(5)]])
    out.append(
        MPCProblem(
            model=model,
            dt=0.5,
            x0=x1,
            ref=ref_line(x1, 4, np.radians(90)),
            horizon=4,
            control_horizon=3,
            free=(0, 1, 2),
            ufix=np.tile(model.hold_control(x1), (3, 1)),
            weights=w,
            term_params=tp,
            kind_table=kinds,
            clearance_kinds=[0],
            clearance_params=cyl.parameter_row()[None],
            clearance_flags=np.array([[1.0, 2.0]]),
            z_terms=np.array([[32.0, 0.25]]),
            neighbours=nb,
            neighbour_flags=np.array([[1.0, 1.0, 4.0]]),
        )
    )
    jungle = Cylinder(name="jungle area 1", x=28.0, y=115.0, radius=44.0, height=6.0)
    x2 = np.array([16.0, 110.0, 8.0, np.radians(95), 6.0, 0.0])
    sd = float(jungle.signed_distance(x2[[0, 1, 4]]))
    out.append(
        MPCProblem(
            model=model,
            dt=0.5,
            x0=x2,
            ref=ref_line(x2, 4, np.radians(100)),
            horizon=4,
            control_horizon=3,
            free=(2,),
            ufix=np.tile(model.hold_control(x2), (3, 1)),
            weights=w,
            term_params=tp,
            kind_table=kinds,
            clearance_kinds=[0],
            clearance_params=jungle.parameter_row()[None],
            clearance_flags=np.array([[1.0, min(2.0, sd)]]),
            z_terms=np.array([[8.0, 0.1 * (8.0 / 6.0) ** 2]]),
        )
    )
    return out

"""Courses shared by the safety tests: a straight course along +Y flown by any model, and
the thin wall with a window that used to be crossed between samples."""

from __future__ import annotations

from swarmpc.framework.io.scenario import scenario_from_dict


def course(
    obstacles,
    *,
    n=3,
    duration=10.0,
    z=12.0,
    v=12.0,
    climb=0.0,
    workspace=None,
    mpc=None,
    model=None,
):
    """A straight course along +Y: a line abreast of ``n`` UAVs 10 m apart behind a leader."""
    offsets = [[10.0 * (i - (n - 1) / 2), 0.0, 0.0] for i in range(n)]
    raw = {
        "scenario": {"name": "safety-test", "duration_s": duration, "dt_s": 0.5, "seed": 0},
        "leader": {
            "x_m": 0.0,
            "y_m": 0.0,
            "z_m": z,
            "v_mps": v,
            "psi_deg": 0.0,
            "lambda_mps": climb,
            "segments": [
                {
                    "t_start_s": 0.0,
                    "t_end_s": duration,
                    "v_mps": v,
                    "yaw_rate_degps": 0.0,
                    "climb_rate_mps": climb,
                }
            ],
        },
        "uavs": [
            {
                "name": f"U{i + 1}",
                "x_m": o[0],
                "y_m": o[1],
                "z_m": z,
                "v_mps": v,
                "psi_deg": 0.0,
                "lambda_mps": 0.0,
            }
            for i, o in enumerate(offsets)
        ],
        "formation": [
            {"t_start_s": 0.0, "t_end_s": duration, "shape": "line", "offsets_m": offsets}
        ],
        "obstacles": obstacles,
    }
    if workspace:
        raw["workspace"] = workspace
    if mpc:
        raw["mpc"] = mpc
    if model:
        raw["model"] = model
    return scenario_from_dict(raw)


#: a 0.3 m thick, 40 m tall, 200 m wide wall at y = 100 m with a 7 m x 7 m window 2 m off the
#: path of a UAV flying along x = 0 at z = 12 m
WINDOW_WALL = {
    "kind": "wall",
    "name": "thin wall",
    "x0_m": -100.0,
    "y0_m": 100.0,
    "x1_m": 100.0,
    "y1_m": 100.0,
    "thickness_m": 0.3,
    "z_max_m": 40.0,
    "openings": [{"start_m": 98.5, "end_m": 105.5, "z_min_m": 9.5, "z_max_m": 16.5}],
}

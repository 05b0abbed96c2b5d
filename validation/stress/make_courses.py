"""Write the stress courses of this directory: the generator's families with harder parameters
than their defaults (denser and thinner, faster movers, 12 UAVs, the MPC's default short
horizon with moving obstacles), plus the two hand-written moving-obstacle courses of
``validation/courses`` with the MPC's default short horizon instead of the 6 they set.

    python validation/stress/make_courses.py          # rewrites validation/stress/*.toml
    swarmpc sweep safety --courses validation/stress --solvers apcmpio --workers 2 --out DIR

Every course is accepted by the generator's rules (passable with the protection radius by
construction); two seeds per parameter set.
"""

from __future__ import annotations

from pathlib import Path

from swarmpc.framework.io.courses import generate_course_text

HERE = Path(__file__).resolve().parent
HAND_WRITTEN = HERE.parent / "courses"

#: name -> (family, UAVs, generator parameters)
SETS: dict[str, tuple[str, int, dict]] = {
    "movers_default_horizon": ("movers", 6, {"horizon_short": None}),
    "movers_fast": (
        "movers",
        6,
        {
            "horizon_short": None,
            "head_on_speed_mps": (7.0, 9.0),
            "crossing_speed_mps": (4.0, 6.0),
            "crossing_radius_m": (10.0, 15.0),
        },
    ),
    "movers_12": ("movers", 12, {"horizon_short": None}),
    "forest_dense_12": ("forest", 12, {"tree_gap_m": 5.0, "n_trees": 70, "shape": "grid"}),
    "forest_infinite_6": (
        "forest",
        6,
        {"tree_gap_m": 5.0, "infinite_trees": True, "tree_radius_m": (1.0, 5.0), "n_trees": 60},
    ),
    "walls_thin_3": (
        "walls",
        6,
        {
            "wall_thickness_m": 0.3,
            "opening_slack_m": 1.0,
            "n_walls": (3, 3),
            "extra_openings": (1, 3),
        },
    ),
    "walls_12": ("walls", 12, {"wall_thickness_m": 0.5}),
    "urban_45_12": ("urban", 12, {"building_yaw_deg": 45.0, "side_street_width_m": 8.0}),
    "mixed_fast": ("mixed", 6, {"speed_mps": 10.0, "horizon_short": None}),
    "mixed_12": ("mixed", 12, {"horizon_short": None}),
}
SEEDS = (1, 2)


def main(out: Path = HERE) -> list[Path]:
    """Write the courses into ``out``; returns the files written."""
    written = []
    for name, (family, n_uav, params) in SETS.items():
        for seed in SEEDS:
            path = out / f"{name}_s{seed}.toml"
            path.write_text(generate_course_text(family, n_uav, seed, **params))
            written.append(path)
    for stem in ("headon_and_crossing", "overtaking"):
        text = (HAND_WRITTEN / f"{stem}.toml").read_text()
        path = out / f"{stem}_paper_horizon.toml"
        path.write_text(text.replace("[mpc]\nhorizon_short = 6\n", ""))
        written.append(path)
    return written


if __name__ == "__main__":
    main()

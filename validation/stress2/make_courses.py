"""Write the second stress round of this directory: the generator's families pushed past the
first round (``validation/stress``) towards the edge of their passability rules, on seeds
no code was tuned on.

    python validation/stress2/make_courses.py          # rewrites validation/stress2/*.toml
    swarmpc sweep safety --courses validation/stress2 --solvers apcmpio --workers 2 --out DIR

    # more seeds of the same sets, written elsewhere (not kept in the repository)
    python validation/stress2/make_courses.py --seeds 23-30 --out DIR

What is harder than the first round: trees 4.5 m apart (the gap rule's floor is 2 R^p = 4 m)
and as thin as 0.5 m, walls 5-10 cm thick with 0.5 m of play in the openings, head-on movers
closing at 18-20 m/s, movers drifting across the path at 5-8 m/s, streets of yawed buildings
with 6 m side streets, and 12 UAVs in each of them; then six sets at the edge of the rules:
trees 4.1 m apart, 0.2 m of play in the openings for 24 UAVs, 24 UAVs among head-on movers,
a leader at 14 m/s (v_max = 15 m/s) through a forest and at 12 m/s through yawed streets,
and a ceiling 12 m above the flight level over a mixed course. Every course is accepted by the
generator's rules (passable with the protection radius by construction); two seeds per set.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from swarmpc.framework.io.courses import generate_course_text

HERE = Path(__file__).resolve().parent

#: name -> (family, UAVs, generator parameters)
SETS: dict[str, tuple[str, int, dict]] = {
    "forest_gap45_12": (
        "forest",
        12,
        {"tree_gap_m": 4.5, "n_trees": 80, "tree_radius_m": (0.5, 4.0)},
    ),
    "forest_gap45_infinite_6": (
        "forest",
        6,
        {"tree_gap_m": 4.5, "infinite_trees": True, "tree_radius_m": (0.5, 3.0), "n_trees": 80},
    ),
    "walls_5cm_3": (
        "walls",
        6,
        {
            "wall_thickness_m": 0.05,
            "opening_slack_m": 0.5,
            "n_walls": (3, 3),
            "wall_spacing_m": (20.0, 30.0),
            "extra_openings": (2, 3),
        },
    ),
    "walls_10cm_12": (
        "walls",
        12,
        {"wall_thickness_m": 0.1, "opening_slack_m": 0.5, "n_walls": (2, 3)},
    ),
    "movers_headon_fast": (
        "movers",
        6,
        {
            "horizon_short": None,
            "head_on": 2,
            "head_on_speed_mps": (10.0, 12.0),
            "head_on_radius_m": (8.0, 12.0),
            "crossing_speed_mps": (6.0, 8.0),
        },
    ),
    "movers_drift_12": (
        "movers",
        12,
        {
            "horizon_short": None,
            "crossing": 2,
            "crossing_speed_mps": (5.0, 7.0),
            "crossing_height_m": 40.0,
            "head_on_speed_mps": (8.0, 10.0),
        },
    ),
    "urban_60_12": ("urban", 12, {"building_yaw_deg": 60.0, "side_street_width_m": 6.0}),
    "mixed_fast_12": ("mixed", 12, {"speed_mps": 10.0, "horizon_short": None}),
    # at the edge of the rules: trees 4.1 m apart, 0.2 m of play in the openings, a leader
    # at 14 m/s (v_max is 15 m/s), 24 UAVs, a ceiling 12 m above the flight level
    "forest_gap41_6": (
        "forest",
        6,
        {"tree_gap_m": 4.1, "n_trees": 90, "tree_radius_m": (0.3, 2.0)},
    ),
    "forest_fast_14": ("forest", 6, {"speed_mps": 14.0, "tree_gap_m": 5.0, "n_trees": 60}),
    "walls_tight_24": (
        "walls",
        24,
        {"wall_thickness_m": 0.2, "opening_slack_m": 0.2, "n_walls": (2, 3)},
    ),
    "movers_24": (
        "movers",
        24,
        {"horizon_short": None, "head_on": 2, "head_on_speed_mps": (8.0, 10.0)},
    ),
    "mixed_ceiling_12": ("mixed", 12, {"ceiling_m": 27.0, "horizon_short": None}),
    "urban_fast_6": ("urban", 6, {"speed_mps": 12.0, "building_yaw_deg": 45.0}),
}
SEEDS = (21, 22)


def main(out: Path = HERE, seeds: tuple[int, ...] = SEEDS) -> list[Path]:
    """Write the courses of ``seeds`` into ``out``; returns the files written."""
    written = []
    for name, (family, n_uav, params) in SETS.items():
        for seed in seeds:
            path = out / f"{name}_s{seed}.toml"
            path.write_text(generate_course_text(family, n_uav, seed, **params))
            written.append(path)
    return written


def _seeds(text: str) -> tuple[int, ...]:
    """``"23-30"`` or ``"23,25"``: the seeds named."""
    lo, sep, hi = text.partition("-")
    if sep:
        return tuple(range(int(lo), int(hi) + 1))
    return tuple(int(v) for v in text.split(","))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=_seeds, default=SEEDS, help="e.g. 23-30 (default 21,22)")
    ap.add_argument("--out", type=Path, default=HERE, help="directory (default: this one)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    main(args.out, args.seeds)

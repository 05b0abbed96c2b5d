"""Write the adversarial courses of this directory: hand-designed situations that neither the
generator's families nor the hand-written courses contain, written to find failures rather
than to pass (none of the controller's parameters was set on them).

    python validation/adversarial/make_courses.py      # rewrites validation/adversarial/*.toml
    swarmpc sweep safety --courses validation/adversarial --solvers apcmpio,ipopt --out DIR

- ``descending_sphere``: a 12 m sphere coming head-on while it sinks through the flight
  level (velocity with a vertical part), ending below the formation's altitude.
- ``turn_in_trees``: the leader turns 90 deg right inside a field of finite trees, some of
  them on the curved track.
- ``ring_20``: 20 UAVs in a 36 m ring through scattered trees and a sphere.
- ``overtaken``: a 8 m sphere overtaking the formation from behind at twice its speed.
- ``dome_under_ceiling``: a 40 m hemisphere on the track under a 35 m ceiling (it cannot be
  climbed over: its top is above the ceiling).
- ``window_off_track``: a 40 m high wall across the track whose only window is 25 m to the
  side of it; hexagon, then a column for the wall, then the hexagon.
- ``crossfire``: two unlimited storm cells crossing the track from both sides at once.
- ``storm_on_track``: an unlimited storm cell of radius 40 m centred on the track (it can
  only be flown around; the case that set the safety horizon's default, docs/safety.md).
- ``slalom_12``: 12 UAVs in a 3 x 4 grid through staggered yawed buildings.

Second round (written after the safety horizon went to 18 steps, to test it on parameters
outside the generator's ranges; flown once as they are, nothing tuned on them):

- ``headon_fast``: a 20 m sphere head-on at 10 m/s (closing at 18 m/s), 2 m off the track.
- ``fast_crossing``: an unlimited storm cell of radius 12 m crossing the track at 6 m/s, timed
  to reach it when the formation does.
- ``window_low``: a 1 m thick wall whose only window (14 m x 10 m) is 2-12 m above the ground,
  below the flight level of 15 m; hexagon, then a column for the window, then the hexagon.
- ``wall_and_mover``: a thin wall with a centred window and a 9 m sphere drifting across in
  front of it at 3 m/s.
- ``forest_turn_12``: 12 UAVs in a 3 x 4 grid turning 60 deg left through unlimited trees.

Third round (structures and traffic the families do not combine; flown once as they are):

- ``canyon_skew``: a 16 m corridor between two 40 m walls under a 35 m ceiling, its axis
  8 deg off the straight track, so that the reference leaves through a wall; the column
  must follow the corridor instead.
- ``u_trap``: a 25 m U-shaped building open toward the swarm, the track straight into its
  back wall (a concave trap; climb out under a 45 m ceiling or go round).
- ``four_movers``: four spheres reach the track within 8 s: from the west low, from the
  east high, head-on while sinking, and straight down from above.
- ``forest_mover_12``: 12 UAVs in a 3 x 4 grid through trees while an 8 m sphere drifts
  across among them.
- ``gates_off_track``: three 100 m thin walls 50 m apart under a ceiling below their tops,
  windows 15 m left, right and left of the straight track (no opening on the reference).
- ``slalom_gates``: the leader slaloms through three 12 m windows in thin walls 47 m apart;
  consecutive windows overlap by 3.3 m, less than a UAV with its protection radius needs.
- ``slow_mover_ahead``: a 30 m cylinder moving along the track at 3 m/s ahead of the
  swarm, under a 25 m ceiling (it must be overtaken at its side).
- ``diagonal_window``: a window on the track in a wall yawed 40 deg across it.
- ``tunnel``: a 60 m tunnel (18 m wide, 22 m high; two side blocks and a floating roof)
  behind the only opening of a 160 m wall, under a ceiling below the wall's top.
- ``bridge``: a bridge deck (a floating box from 17.5 to 30 m) across the track on two
  piers, the crown of the hexagon at 16.5 m, under a 34 m ceiling (under or over).
- ``mover_in_window``: a 5 m sphere comes head-on through the only window of a 160 m wall
  while the column approaches it (the passage is blocked while it passes; the UAVs cannot
  stop, v_min = 5 m/s).
- ``pincer``: two unlimited 10 m storm cells close in on the track from both sides at
  4 m/s and pass through each other.

Fourth round (kinds and sizes the first three do not have; flown once as they are):

- ``elevator``: a 10 m sphere rising through the flight level on the track at 3 m/s.
- ``hemisphere_field``: six hemispheres (radius 9-18 m) on and beside the track, flight
  level 12 m (leap or bypass, eqs. 16-18, for domes).
- ``quarter_step_forest``: trees sampled at 0.25 s (the 9 s safety horizon is 36 steps).
- ``narrow_slot``: a 2 m thick wall whose window on the track is 7 m x 8 m (1.5 m of slack
  on each side of a UAV with its protection radius).
- ``line_abreast_9``: 9 UAVs abreast, 64 m wide, at a 30 m gap between two 40 m buildings
  (the outer UAVs must leave their slots).
- ``cut_in``: a 7 m sphere overtakes from behind-left at 13 m/s and cuts across the
  formation.
- ``turn_into_wall``: a 90 deg left turn, then a wall across the new track (window on it).
- ``ceiling_climb`` / ``ground_dive``: the leader climbs until the upper slots are above a
  30 m ceiling's band / descends until the lower slots are below the ground's.
- ``cluster_mixed``: a box with a sphere on its roof, a 14 m gap, a cylinder and a
  hemisphere touching it: one structure of four kinds.
- ``single_uav``: one UAV through a window while a sphere crosses behind the wall.
- ``headon_grid_12``: 12 UAVs in a 3 x 4 grid, a 12 m sphere head-on at 8 m/s.

Fifth round (moving boxes, narrow altitude bands, larger swarms, rate-limit turns; flown once
as they are):

- ``sliding_door``: a door (a floating box) slides off the only window of a wall at 1.5 m/s,
  clearing it 5 s before the column's head arrives.
- ``crossing_box``: a floating box yawed 30 deg (30 m x 10 m x 10 m) crosses the track at
  the flight level at 4 m/s.
- ``zigzag_trees``: the leader zig-zags at +-10 deg/s (the yaw-rate limit) every 4 s
  through unlimited trees.
- ``low_band``: the hexagon at 5 m under a 9 m ceiling (a 5 m band for the centres), over a
  2.5 m box on the track.
- ``grid_16_trees``: 16 UAVs in a 4 x 4 grid 7 m apart through trees 16-20 m apart.
- ``letterbox``: a 5 m band for the centres (12-17 m) between a 10 m block and a slab from
  19 m to the ceiling, 40 m deep and 120 m wide.
- ``chased_to_window``: a 10 m sphere overtakes on the track at 12 m/s before the only
  window of a wall.
- ``anvil``: an 8 m sphere flies with the swarm and falls onto it at 4 m/s.
- ``slow_leader_window``: the leader at 5.5 m/s (v_min 5 m/s) toward a wall whose only
  window is 10 m off the track.
- ``funnel``: two buildings yawed +-20 deg narrowing to a 24 m exit.
- ``ring_24``: 24 UAVs in a 40 m ring through sparse trees and a head-on sphere.
- ``diagonal_mover``: an unlimited 6 m cell crosses the track diagonally from ahead-right.

Sixth round (dead ends, openings too small to use, slow traffic inside the formation, many
movers at once; flown once as they are):

- ``dead_end``: a wall across the whole workspace (x in [-120, 120] m) up to the 40 m ceiling,
  without an opening: the reference runs into it and the swarm, which cannot stop, must turn
  back inside the workspace.
- ``sieve``: four 3 m x 3 m windows on the track (a UAV with its protection radius needs
  4 m) and, in a second wall touching the first, one 16 m x 14 m window 30-46 m to the east.
- ``v_walls``: two thin walls converging in a V to a 9 m gap on the track; a column for the
  gap.
- ``mixed_yawed_12``: 12 UAVs in a 3 x 4 grid through yawed buildings, floating spheres,
  domes and trees of every kind at once.
- ``convoy``: a 6 m sphere on the track at the flight level flying north at 7 m/s, 30 m
  ahead of the hexagon's centre at 8 m/s (overtaken at 1 m/s: beside the UAVs for ~20 s).
- ``eight_movers``: eight spheres (4-8 m) from eight directions at 3-7 m/s, each timed to
  cross the track where the hexagon is, between 8 s and 29 s.
- ``staircase``: three buildings on the track, 10, 20 and 30 m tall, under a 45 m ceiling
  (the leap rule three times).
- ``near_wall_start``: a column starts 30 m before a wall whose only window is 6 m to the
  side of the track (3.75 s to the wall).

Seventh round (turning back: dead ends for more UAVs, other geometries and speeds, the
regime where no plan may hold every row for the whole safety horizon; written after the
hazard order changed to ``"earliest"``, flown once as they are):

- ``dead_end_12``: 12 UAVs in a 3 x 4 grid into a wall across the whole workspace (x in
  [-150, 150] m) up to the 40 m ceiling.
- ``dead_end_yawed``: a dead end yawed 26.6 deg across the track (the wall runs from
  (-120, 140) to (120, 260) m), so that the swarm meets it unevenly.
- ``dead_end_low``: a dead end under a 24 m ceiling (9 m above the flight level).
- ``dead_end_mover``: a dead end and a 6 m sphere coming from it head-on at 4 m/s, 20 m east
  of the track, while the swarm turns back.
- ``box_canyon``: a canyon 120 m wide and 180 m deep (two side walls and a back wall, all
  up to the 40 m ceiling) open toward the swarm; a loiter circle is 57 m across.
- ``dead_end_ring_20``: 20 UAVs in a 25 m ring into a dead end.
- ``dead_end_fast``: a dead end at 11 m/s (loiter radius 63 m) in a workspace 300 m wide.
- ``corner_exit``: a wall across the track from the west side of the workspace to x = 60 m;
  the way on is round its east end (90 m to the workspace's east side), which no opening
  rule names.

Every course starts with every UAV clear of every obstacle's protection zone and is passable
with the protection radius (checked by ``swarmpc run``'s scenario checks and by flying it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from swarmpc.framework.io.scenario import scenario_from_table, table_to_toml

HERE = Path(__file__).resolve().parent
INF = math.inf
HEXAGON = [
    [0.0, 9.0, 1.5],
    [7.79, 4.5, -1.5],
    [7.79, -4.5, 1.5],
    [0.0, -9.0, -1.5],
    [-7.79, -4.5, 1.5],
    [-7.79, 4.5, -1.5],
]
COLUMN = [[0.0, 17.5, 0.0], [0.0, 10.5, 0.0], [0.0, -3.5, 0.0], [0.0, -17.5, 0.0],
          [0.0, -10.5, 0.0], [0.0, 3.5, 0.0]]  # fmt: skip


def course(
    name: str,
    description: str,
    duration: float,
    offsets: list[list[float]],
    obstacles: list[dict[str, Any]],
    *,
    seed: int,
    speed: float = 8.0,
    altitude: float = 15.0,
    segments: list[tuple[float, float, float]] | None = None,
    phases: list[tuple[float, float, str, list[list[float]]]] | None = None,
    workspace: dict[str, float] | None = None,
    dt: float = 0.5,
) -> dict[str, Any]:
    """The TOML table of a course: the leader heading north (+y) from the origin at
    ``speed`` and ``altitude``, the UAVs starting on their first slots, ``segments`` (t0,
    t1, yaw rate deg/s[, climb rate m/s]) of the leader, ``phases`` of the formation
    (default: ``offsets`` throughout), the ground as the workspace floor, sample period
    ``dt`` (s)."""
    segs = [(*g, 0.0)[:4] for g in (segments or [(0.0, duration, 0.0)])]
    uavs = [
        {"name": f"UAV{i + 1}", "x_m": o[0], "y_m": o[1], "z_m": altitude + o[2],
         "v_mps": speed, "psi_deg": 0.0}
        for i, o in enumerate(offsets)
    ]  # fmt: skip
    formation = [
        {"t_start_s": t0, "t_end_s": t1, "shape": shape, "offsets_m": offs}
        for t0, t1, shape, offs in (phases or [(0.0, duration, "start", offsets)])
    ]
    return {
        "scenario": {"name": name, "description": description, "duration_s": duration,
                     "dt_s": dt, "seed": seed},
        "leader": {
            "x_m": 0.0, "y_m": 0.0, "z_m": altitude, "v_mps": speed, "psi_deg": 0.0,
            "lambda_mps": 0.0,
            "segments": [
                {"t_start_s": t0, "t_end_s": t1, "v_mps": speed, "yaw_rate_degps": w,
                 "climb_rate_mps": c}
                for t0, t1, w, c in segs
            ],
        },
        "uavs": uavs,
        "formation": formation,
        "obstacles": obstacles,
        "workspace": {"z_min_m": 0.0, **(workspace or {})},
    }  # fmt: skip


def tree(name: str, x: float, y: float, r: float, h: float = 40.0) -> dict[str, Any]:
    return {"kind": "cylinder", "name": name, "x_m": x, "y_m": y, "radius_m": r, "height_m": h}


def ring(n: int, radius: float) -> list[list[float]]:
    return [
        [radius * math.sin(2 * math.pi * i / n), radius * math.cos(2 * math.pi * i / n), 0.0]
        for i in range(n)
    ]


def grid(rows: int, cols: int, spacing: float) -> list[list[float]]:
    return [
        [(c - (cols - 1) / 2) * spacing, -(r - (rows - 1) / 2) * spacing, 0.0]
        for r in range(rows)
        for c in range(cols)
    ]


def window_wall(
    name: str,
    y: float,
    x0: float,
    x1: float,
    thickness: float,
    top: float,
    opening: tuple[float, float, float, float],
) -> dict[str, Any]:
    """A wall across the track at ``y`` from x0 to x1, from the ground to ``top``, with one
    opening ``(start, end, z_min, z_max)`` (m along the wall from x0, m up)."""
    start, end, lo, hi = opening
    return {
        "kind": "wall", "name": name, "x0_m": x0, "y0_m": y, "x1_m": x1, "y1_m": y,
        "thickness_m": thickness, "z_min_m": 0.0, "z_max_m": top,
        "openings": [{"start_m": start, "end_m": end, "z_min_m": lo, "z_max_m": hi}],
    }  # fmt: skip


def gate_walls(
    ys: list[float], starts: list[float], width: float, z: tuple[float, float]
) -> list[dict[str, Any]]:
    """Thin gates ``gate 1, 2, ...``: 0.6 m walls 30 m high across the track from x = -50 to
    50 m at each of ``ys``, each with one window ``width`` wide from ``starts[i]`` (m along
    the wall from its west end) over the altitudes ``z``."""
    return [
        window_wall(f"gate {i + 1}", y, -50.0, 50.0, 0.6, 30.0, (a, a + width, *z))
        for i, (y, a) in enumerate(zip(ys, starts, strict=True))
    ]


def column_phases(t0: float, t1: float, duration: float) -> list:
    """Hexagon, a column from ``t0`` to ``t1`` (s), then the hexagon to ``duration``."""
    return [(0.0, t0, "hexagon", HEXAGON), (t0, t1, "column", COLUMN),
            (t1, duration, "hexagon", HEXAGON)]  # fmt: skip


def courses() -> dict[str, dict[str, Any]]:
    out = {}
    out["descending_sphere"] = course(
        "descending-sphere",
        "hexagon; a 12 m sphere head-on at 2 m/s, sinking at 1.2 m/s through the flight level",
        40.0,
        HEXAGON,
        [
            {
                "kind": "sphere",
                "name": "sinking",
                "x_m": 3.0,
                "y_m": 200.0,
                "z_m": 45.0,
                "radius_m": 12.0,
                "velocity_mps": [0.0, -2.0, -1.2],
            }
        ],  # fmt: skip
        seed=21,
    )
    # the leader turns 90 deg right between 12 s and 27 s (6 deg/s): its track bends from
    # north to east around the point (76.4, 96); trees on and beside the bend
    trees = [
        tree("t1", 0.0, 80.0, 2.5),
        tree("t2", 14.0, 60.0, 3.0),
        tree("t3", -13.0, 95.0, 2.0),
        tree("t4", 25.0, 130.0, 3.0),
        tree("t5", 40.0, 150.0, 2.5),
        tree("t6", 60.0, 160.0, 3.5, 25.0),
        tree("t7", 62.0, 138.0, 2.0),
        tree("t8", 95.0, 175.0, 3.0),
        tree("t9", 120.0, 172.0, 2.5),
        tree("t10", 150.0, 185.0, 3.0),
        tree("t11", 175.0, 160.0, 2.0),
    ]
    out["turn_in_trees"] = course(
        "turn-in-trees",
        "hexagon; the leader turns 90 deg right through finite trees, some on the bend",
        40.0,
        HEXAGON,
        trees,
        seed=22,
        segments=[(0.0, 12.0, 0.0), (12.0, 27.0, 6.0), (27.0, 40.0, 0.0)],
    )
    rng_trees = [
        tree("r1", -20.0, 110.0, 3.0), tree("r2", 18.0, 130.0, 2.5), tree("r3", 0.0, 170.0, 3.0),
        tree("r4", -35.0, 190.0, 2.0), tree("r5", 38.0, 200.0, 3.0), tree("r6", 5.0, 240.0, 2.5),
    ]  # fmt: skip
    rng_trees.append(
        {
            "kind": "sphere",
            "name": "balloon",
            "x_m": -12.0,
            "y_m": 215.0,
            "z_m": 15.0,
            "radius_m": 8.0,
        }  # fmt: skip
    )
    out["ring_20"] = course(
        "ring-20",
        "20 UAVs in a 36 m ring through scattered trees and a sphere",
        36.0,
        ring(20, 36.0),
        rng_trees,
        seed=23,
    )
    out["overtaken"] = course(
        "overtaken",
        "hexagon; an 8 m sphere overtakes from 70 m behind at 16 m/s along the track",
        30.0,
        HEXAGON,
        [
            {
                "kind": "sphere",
                "name": "overtaker",
                "x_m": 1.0,
                "y_m": -70.0,
                "z_m": 15.0,
                "radius_m": 8.0,
                "velocity_mps": [0.0, 16.0, 0.0],
            }
        ],  # fmt: skip
        seed=24,
    )
    out["dome_under_ceiling"] = course(
        "dome-under-ceiling",
        "hexagon; a 40 m hemisphere on the track under a 35 m ceiling",
        45.0,
        HEXAGON,
        [
            {
                "kind": "hemisphere",
                "name": "dome",
                "x_m": 0.0,
                "y_m": 200.0,
                "z_m": 0.0,
                "radius_m": 40.0,
            }
        ],  # fmt: skip
        seed=25,
        workspace={"z_max_m": 35.0},
    )
    wall = window_wall("wall", 180.0, -60.0, 60.0, 1.0, 40.0, (78.0, 92.0, 9.0, 21.0))
    out["window_off_track"] = course(
        "window-off-track",
        "hexagon -> column -> hexagon; a 40 m wall whose only window is 25 m off the track",
        45.0,
        HEXAGON,
        [wall],
        seed=26,
        phases=column_phases(8.0, 32.0, 45.0),
    )
    out["crossfire"] = course(
        "crossfire",
        "hexagon; two unlimited storm cells cross the track from both sides at once",
        40.0,
        HEXAGON,
        [
            {
                "kind": "cylinder",
                "name": "cell west",
                "x_m": -84.0,
                "y_m": 170.0,
                "radius_m": 8.0,
                "height_m": INF,
                "velocity_mps": [4.0, 0.0, 0.0],
            },
            {
                "kind": "cylinder",
                "name": "cell east",
                "x_m": 84.0,
                "y_m": 200.0,
                "radius_m": 8.0,
                "height_m": INF,
                "velocity_mps": [-4.0, 0.0, 0.0],
            },
        ],  # fmt: skip
        seed=27,
    )
    out["storm_on_track"] = course(
        "storm-on-track",
        "hexagon; an unlimited storm cell of radius 40 m centred on the track",
        45.0,
        HEXAGON,
        [
            {
                "kind": "cylinder",
                "name": "storm",
                "x_m": 0.0,
                "y_m": 200.0,
                "radius_m": 40.0,
                "height_m": INF,
            }
        ],  # fmt: skip
        seed=29,
    )
    blocks = []
    for j in range(5):
        side = 1.0 if j % 2 == 0 else -1.0
        blocks.append(
            {
                "kind": "box",
                "name": f"block {j + 1}",
                "x_m": side * 22.0,
                "y_m": 90.0 + 45.0 * j,
                "half_width_x_m": 14.0,
                "half_width_y_m": 6.0,
                "z_min_m": 0.0,
                "z_max_m": 30.0,
                "yaw_deg": 20.0 * side,
            }  # fmt: skip
        )
    out["headon_fast"] = course(
        "headon-fast",
        "hexagon; a 20 m sphere head-on at 10 m/s, 2 m off the track",
        35.0,
        HEXAGON,
        [
            {
                "kind": "sphere",
                "name": "fast ball",
                "x_m": 2.0,
                "y_m": 420.0,
                "z_m": 15.0,
                "radius_m": 20.0,
                "velocity_mps": [0.0, -10.0, 0.0],
            }
        ],  # fmt: skip
        seed=31,
    )
    # the cell reaches the track (x = 0) at t = 20 s, when the leader is at y = 160
    out["fast_crossing"] = course(
        "fast-crossing",
        "hexagon; an unlimited 12 m storm cell crossing the track at 6 m/s",
        40.0,
        HEXAGON,
        [
            {
                "kind": "cylinder",
                "name": "fast cell",
                "x_m": -120.0,
                "y_m": 160.0,
                "radius_m": 12.0,
                "height_m": INF,
                "velocity_mps": [6.0, 0.0, 0.0],
            }
        ],  # fmt: skip
        seed=32,
    )
    low = window_wall("low window wall", 170.0, -50.0, 50.0, 1.0, 35.0, (43.0, 57.0, 2.0, 12.0))
    out["window_low"] = course(
        "window-low",
        "hexagon -> column -> hexagon; the only window is 2-12 m above the ground, below the "
        "flight level",
        40.0,
        HEXAGON,
        [low],
        seed=33,
        phases=column_phases(8.0, 28.0, 40.0),
    )
    mid = window_wall("wall", 190.0, -50.0, 50.0, 0.8, 30.0, (42.0, 58.0, 8.0, 22.0))
    out["wall_and_mover"] = course(
        "wall-and-mover",
        "hexagon -> column -> hexagon; a 9 m sphere drifts across in front of a thin wall's window",
        45.0,
        HEXAGON,
        [
            mid,
            {
                "kind": "sphere",
                "name": "drifter",
                "x_m": -60.0,
                "y_m": 150.0,
                "z_m": 15.0,
                "radius_m": 9.0,
                "velocity_mps": [3.0, 0.0, 0.0],
            },
        ],  # fmt: skip
        seed=34,
        phases=column_phases(8.0, 32.0, 45.0),
    )
    # the leader turns left 4 deg/s for 15 s (60 deg) from t = 10 s; trees along the bend
    bend = [
        tree("b1", -6.0, 70.0, 2.0, INF), tree("b2", 20.0, 95.0, 3.0, INF),
        tree("b3", -25.0, 120.0, 2.5, INF), tree("b4", -10.0, 150.0, 2.0, INF),
        tree("b5", -55.0, 150.0, 3.0, INF), tree("b6", -40.0, 185.0, 2.5, INF),
        tree("b7", -85.0, 175.0, 2.0, INF), tree("b8", -110.0, 215.0, 3.0, INF),
        tree("b9", -135.0, 190.0, 2.5, INF), tree("b10", -160.0, 240.0, 2.0, INF),
    ]  # fmt: skip
    out["forest_turn_12"] = course(
        "forest-turn-12",
        "12 UAVs in a 3 x 4 grid turning 60 deg left through unlimited trees",
        40.0,
        grid(3, 4, 10.0),
        bend,
        seed=35,
        segments=[(0.0, 10.0, 0.0), (10.0, 25.0, -4.0), (25.0, 40.0, 0.0)],
    )
    out["slalom_12"] = course(
        "slalom-12",
        "12 UAVs in a 3 x 4 grid through staggered yawed buildings",
        40.0,
        grid(3, 4, 10.0),
        blocks,
        seed=28,
    )
    out.update(third_round())
    return out


def box(name: str, x: float, y: float, hx: float, hy: float, top: float, yaw: float = 0.0):
    """A box from the ground to ``top`` centred at (x, y), half widths (hx, hy), yawed."""
    return {"kind": "box", "name": name, "x_m": x, "y_m": y, "half_width_x_m": hx,
            "half_width_y_m": hy, "z_min_m": 0.0, "z_max_m": top, "yaw_deg": yaw}  # fmt: skip


def sphere(name: str, at: tuple[float, float, float], r: float, v=(0.0, 0.0, 0.0)):
    """A sphere of radius ``r`` at ``at`` moving at ``v`` (m/s)."""
    return {"kind": "sphere", "name": name, "x_m": at[0], "y_m": at[1], "z_m": at[2],
            "radius_m": r, "velocity_mps": list(v)}  # fmt: skip


def third_round() -> dict[str, dict[str, Any]]:
    """The third round (see the module docstring)."""
    out = {}
    # a corridor 16 m wide between two 40 m walls under a 35 m ceiling, its axis yawed 8 deg
    # off the track: at its far end the reference is 16.7 m to the side of its axis
    yaw = 8.0
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    mid = (60.0 * s, 100.0 + 60.0 * c)  # the axis from (0, 100), 120 m long, turned to +x
    walls = [
        box(f"canyon {side}", mid[0] + k * 9.0 * c, mid[1] - k * 9.0 * s, 1.0, 60.0, 40.0, yaw)
        for side, k in (("west", -1.0), ("east", 1.0))
    ]
    out["canyon_skew"] = course(
        "canyon-skew",
        "hexagon -> column -> hexagon; a 16 m corridor under a ceiling, 8 deg off the track",
        45.0,
        HEXAGON,
        walls,
        seed=41,
        phases=column_phases(5.0, 34.0, 45.0),
        workspace={"z_max_m": 35.0},
    )
    # a U open toward the swarm, the track straight into its back wall; 25 m high under a
    # 45 m ceiling: climb out or go round
    out["u_trap"] = course(
        "u-trap",
        "hexagon; a 25 m U-shaped building open toward the swarm, the track into its back wall",
        45.0,
        HEXAGON,
        [
            box("back", 0.0, 200.0, 30.0, 1.5, 25.0),
            box("west arm", -28.5, 180.0, 1.5, 20.0, 25.0),
            box("east arm", 28.5, 180.0, 1.5, 20.0, 25.0),
        ],  # fmt: skip
        seed=42,
        workspace={"z_max_m": 45.0},
    )
    # four movers reach the track within 8 s of each other, at different heights
    out["four_movers"] = course(
        "four-movers",
        "hexagon; four spheres cross the track within 8 s: from both sides, head-on sinking, "
        "from above",
        40.0,
        HEXAGON,
        [
            sphere("west low", (-90.0, 150.0, 10.0), 7.0, (5.0, 0.0, 0.0)),
            sphere("east high", (80.0, 190.0, 20.0), 6.0, (-4.0, 0.0, 0.0)),
            sphere("head-on", (-3.0, 330.0, 24.0), 9.0, (0.0, -6.0, -0.4)),
            sphere("from above", (6.0, 200.0, 60.0), 8.0, (0.0, 0.0, -2.0)),
        ],  # fmt: skip
        seed=43,
    )
    trees = [
        tree("f1", -12.0, 80.0, 2.5), tree("f2", 14.0, 95.0, 3.0), tree("f3", 2.0, 125.0, 2.0),
        tree("f4", -24.0, 140.0, 3.0), tree("f5", 26.0, 150.0, 2.5), tree("f6", -4.0, 175.0, 3.5),
        tree("f7", 18.0, 200.0, 2.0), tree("f8", -20.0, 215.0, 2.5), tree("f9", 5.0, 240.0, 3.0),
    ]  # fmt: skip
    trees.append(sphere("drifter", (-70.0, 170.0, 15.0), 8.0, (4.0, 0.0, 0.0)))
    out["forest_mover_12"] = course(
        "forest-mover-12",
        "12 UAVs in a 3 x 4 grid through trees while an 8 m sphere drifts across among them",
        40.0,
        grid(3, 4, 10.0),
        trees,
        seed=44,
    )
    gates = gate_walls([120.0, 170.0, 220.0], [28.0, 58.0, 28.0], 14.0, (8.0, 22.0))
    out["gates_off_track"] = course(
        "gates-off-track",
        "hexagon -> column -> hexagon; three 100 m thin walls 50 m apart under a ceiling, "
        "windows 15 m left, right, left of the straight track",
        45.0,
        HEXAGON,
        gates,
        seed=45,
        phases=column_phases(6.0, 36.0, 45.0),
        workspace={"z_max_m": 28.0},
    )
    # the leader slaloms (7 deg/s, heading within +-21 deg) through three 12 m windows
    # centred on its track: at t = 15, 21, 27 s it is at x = -8.7, 0.0, -8.7 m; the windows
    # overlap by 3.3 m, less than a UAV with its protection radius needs
    slalom = gate_walls([118.9, 165.9, 212.8], [35.3, 44.0, 35.3], 12.0, (9.0, 21.0))
    out["slalom_gates"] = course(
        "slalom-gates",
        "hexagon -> column -> hexagon; the leader slaloms through three 12 m windows in thin "
        "walls 47 m apart, under a ceiling",
        45.0,
        HEXAGON,
        slalom,
        seed=48,
        segments=[
            (0.0, 9.0, 0.0),
            (9.0, 12.0, -7.0),
            (12.0, 18.0, 7.0),
            (18.0, 24.0, -7.0),
            (24.0, 27.0, 7.0),
            (27.0, 45.0, 0.0),
        ],  # fmt: skip
        phases=column_phases(5.0, 36.0, 45.0),
        workspace={"z_max_m": 28.0},
    )
    out["slow_mover_ahead"] = course(
        "slow-mover-ahead",
        "hexagon; a 30 m high cylinder of radius 8 m moves along the track at 3 m/s ahead of "
        "the swarm, under a 25 m ceiling: it must be passed at its side",
        40.0,
        HEXAGON,
        [
            {
                "kind": "cylinder",
                "name": "slow",
                "x_m": 1.0,
                "y_m": 60.0,
                "radius_m": 8.0,
                "height_m": 30.0,
                "velocity_mps": [0.0, 3.0, 0.0],
            }
        ],  # fmt: skip
        seed=46,
        workspace={"z_max_m": 25.0},
    )
    # a wall yawed 40 deg across the track, its window on the track
    wy, half = math.radians(40.0), 60.0
    diag = {
        "kind": "wall", "name": "diagonal", "x0_m": -half * math.cos(wy),
        "y0_m": 180.0 - half * math.sin(wy), "x1_m": half * math.cos(wy),
        "y1_m": 180.0 + half * math.sin(wy), "thickness_m": 1.0, "z_min_m": 0.0,
        "z_max_m": 35.0,
        "openings": [{"start_m": half - 8.0, "end_m": half + 8.0, "z_min_m": 8.0,
                      "z_max_m": 22.0}],
    }  # fmt: skip
    out["diagonal_window"] = course(
        "diagonal-window",
        "hexagon -> column -> hexagon; a window on the track in a wall yawed 40 deg",
        40.0,
        HEXAGON,
        [diag],
        seed=47,
        phases=column_phases(8.0, 30.0, 40.0),
        workspace={"z_max_m": 30.0},
    )
    out.update(confined())
    out.update(fourth_round())
    out.update(fifth_round())
    out.update(sixth_round())
    out.update(seventh_round())
    return out


def slab(name: str, x: float, y: float, hx: float, hy: float, z0: float, z1: float):
    """An axis-aligned box from ``z0`` to ``z1`` (m; a floating one when ``z0 > 0``)."""
    return {**box(name, x, y, hx, hy, z1), "z_min_m": z0}


def confined() -> dict[str, dict[str, Any]]:
    """The third round's confined spaces and blocked passages (see the module docstring)."""
    out = {}
    front = {
        "kind": "wall", "name": "front", "x0_m": -80.0, "y0_m": 150.0, "x1_m": 80.0,
        "y1_m": 150.0, "thickness_m": 1.0, "z_min_m": 0.0, "z_max_m": 40.0,
        "openings": [{"start_m": 71.0, "end_m": 89.0, "z_min_m": 0.5, "z_max_m": 22.0}],
    }  # fmt: skip
    out["tunnel"] = course(
        "tunnel",
        "hexagon -> column -> hexagon; a 60 m tunnel 18 m wide and 22 m high through a 160 m "
        "wall, under a ceiling",
        45.0,
        HEXAGON,
        [
            front,
            slab("west side", -14.0, 180.5, 5.0, 30.0, 0.0, 40.0),
            slab("east side", 14.0, 180.5, 5.0, 30.0, 0.0, 40.0),
            slab("roof", 0.0, 180.5, 9.0, 30.0, 22.0, 40.0),
        ],  # fmt: skip
        seed=51,
        phases=column_phases(6.0, 34.0, 45.0),
        workspace={"z_max_m": 38.0},
    )
    out["bridge"] = course(
        "bridge",
        "hexagon; a bridge deck (a floating box 17.5-30 m) across the track with two piers, "
        "under a 34 m ceiling",
        40.0,
        HEXAGON,
        [
            slab("bridge", 0.0, 160.0, 80.0, 6.0, 17.5, 30.0),
            tree("pier west", -25.0, 160.0, 3.0, 17.5),
            tree("pier east", 25.0, 160.0, 3.0, 17.5),
        ],
        seed=52,
        workspace={"z_max_m": 34.0},
    )
    out["mover_in_window"] = course(
        "mover-in-window",
        "hexagon -> column -> hexagon; a 5 m sphere comes head-on through the only window of a "
        "160 m wall",
        45.0,
        HEXAGON,
        [
            window_wall("wall", 180.0, -80.0, 80.0, 1.0, 40.0, (73.0, 87.0, 8.0, 22.0)),
            sphere("through the window", (0.0, 262.0, 15.0), 5.0, (0.0, -5.0, 0.0)),
        ],  # fmt: skip
        seed=53,
        phases=column_phases(6.0, 36.0, 45.0),
        workspace={"z_max_m": 40.0},
    )
    cell = {"kind": "cylinder", "radius_m": 10.0, "height_m": INF, "y_m": 150.0}
    out["pincer"] = course(
        "pincer",
        "hexagon; two unlimited 10 m cells close in on the track from both sides and pass "
        "through each other",
        40.0,
        HEXAGON,
        [
            {**cell, "name": "west", "x_m": -60.0, "velocity_mps": [4.0, 0.0, 0.0]},
            {**cell, "name": "east", "x_m": 60.0, "velocity_mps": [-4.0, 0.0, 0.0]},
        ],  # fmt: skip
        seed=54,
    )
    return out


def line(n: int, spacing: float) -> list[list[float]]:
    """``n`` UAVs abreast (across the track), ``spacing`` m apart."""
    return [[(i - (n - 1) / 2) * spacing, 0.0, 0.0] for i in range(n)]


def fourth_round() -> dict[str, dict[str, Any]]:
    """The fourth round (see the module docstring)."""
    out = {}
    # the sphere's centre crosses the flight level (15 m) at t = 19 s, when the hexagon's
    # centre is at y = 152 m
    out["elevator"] = course(
        "elevator",
        "hexagon; a 10 m sphere rises through the flight level on the track at 3 m/s",
        35.0,
        HEXAGON,
        [sphere("rising", (0.0, 150.0, -42.0), 10.0, (0.0, 0.0, 3.0))],
        seed=61,
        workspace={"z_max_m": 40.0},
    )
    out["hemisphere_field"] = course(
        "hemisphere-field",
        "hexagon at 12 m; six hemispheres of radius 9-18 m on and beside the track",
        40.0,
        HEXAGON,
        [
            {
                "kind": "hemisphere",
                "name": f"dome {i + 1}",
                "x_m": x,
                "y_m": y,
                "z_m": 0.0,
                "radius_m": r,
            }
            for i, (x, y, r) in enumerate(
                [
                    (0.0, 90.0, 12.0),
                    (-22.0, 130.0, 15.0),
                    (20.0, 150.0, 10.0),
                    (5.0, 195.0, 18.0),
                    (-15.0, 240.0, 9.0),
                    (25.0, 245.0, 14.0),
                ]
            )
        ],  # fmt: skip
        seed=62,
        altitude=12.0,
        workspace={"z_max_m": 40.0},
    )
    quarter = [
        tree("q1", 4.0, 70.0, 2.5, INF), tree("q2", -14.0, 95.0, 3.0, 25.0),
        tree("q3", 16.0, 115.0, 2.0, INF), tree("q4", -3.0, 140.0, 3.5, INF),
        tree("q5", 22.0, 165.0, 2.5, 20.0), tree("q6", -20.0, 175.0, 2.0, INF),
        tree("q7", 6.0, 200.0, 3.0, INF),
    ]  # fmt: skip
    out["quarter_step_forest"] = course(
        "quarter-step-forest",
        "hexagon through trees sampled at 0.25 s (the safety horizon is a time: 36 steps)",
        32.0,
        HEXAGON,
        quarter,
        seed=63,
        dt=0.25,
    )
    out["narrow_slot"] = course(
        "narrow-slot",
        "hexagon -> column -> hexagon; a 2 m thick wall whose window on the track is 7 m wide "
        "and 8 m high (1.5 m of slack on each side of a UAV with its protection radius)",
        40.0,
        HEXAGON,
        [window_wall("thick wall", 170.0, -50.0, 50.0, 2.0, 35.0, (46.5, 53.5, 11.0, 19.0))],
        seed=64,
        phases=column_phases(6.0, 30.0, 40.0),
    )
    out["line_abreast_9"] = course(
        "line-abreast-9",
        "9 UAVs abreast, 8 m apart (64 m wide), at a 30 m gap between two 40 m buildings",
        40.0,
        line(9, 8.0),
        [
            box("west block", -35.0, 150.0, 20.0, 10.0, 40.0),
            box("east block", 35.0, 150.0, 20.0, 10.0, 40.0),
        ],  # fmt: skip
        seed=65,
    )
    # relative to the leader the sphere closes from 60 m behind at 5 m/s while drifting
    # from 25 m left to the right at 2 m/s: it crosses the track among the hexagon
    out["cut_in"] = course(
        "cut-in",
        "hexagon; a 7 m sphere overtakes from behind-left at 13 m/s and cuts across the formation",
        30.0,
        HEXAGON,
        [sphere("cutter", (-25.0, -60.0, 15.0), 7.0, (2.0, 13.0, 0.0))],
        seed=66,
    )
    # a 90 deg left turn (radius 76.4 m) from t = 8 s to 23 s; the track then heads west
    # along y = 140.4 m into a wall across it at x = -130 m with its window on the track
    turn_wall = {
        "kind": "wall", "name": "wall after the turn", "x0_m": -130.0, "y0_m": 90.0,
        "x1_m": -130.0, "y1_m": 190.0, "thickness_m": 1.0, "z_min_m": 0.0, "z_max_m": 35.0,
        "openings": [{"start_m": 43.4, "end_m": 57.4, "z_min_m": 8.0, "z_max_m": 22.0}],
    }  # fmt: skip
    out["turn_into_wall"] = course(
        "turn-into-wall",
        "hexagon -> column -> hexagon; a 90 deg left turn, then a wall across the new track "
        "with its window on the track",
        42.0,
        HEXAGON,
        [turn_wall, tree("inside the bend", -50.0, 100.0, 3.0, INF)],
        seed=67,
        segments=[(0.0, 8.0, 0.0), (8.0, 23.0, -6.0), (23.0, 42.0, 0.0)],
        phases=column_phases(18.0, 38.0, 42.0),
    )
    out["ceiling_climb"] = course(
        "ceiling-climb",
        "hexagon; the leader climbs from 12 to 32 m under a 30 m ceiling (the upper slots end "
        "above the band the UAVs may use), among trees",
        35.0,
        HEXAGON,
        [
            tree("c1", -10.0, 110.0, 2.5, INF),
            tree("c2", 12.0, 160.0, 3.0, INF),
            tree("c3", 0.0, 210.0, 2.0, INF),
        ],  # fmt: skip
        seed=68,
        altitude=12.0,
        segments=[(0.0, 5.0, 0.0), (5.0, 15.0, 0.0, 2.0), (15.0, 35.0, 0.0)],
        workspace={"z_max_m": 30.0},
    )
    out["ground_dive"] = course(
        "ground-dive",
        "hexagon; the leader descends from 15 m to the ground (its lower slots end below it) "
        "through trees and over a low box",
        35.0,
        HEXAGON,
        [
            tree("g1", 8.0, 100.0, 2.5, INF),
            tree("g2", -12.0, 150.0, 3.0, INF),
            box("low block", 2.0, 200.0, 10.0, 6.0, 4.0),
        ],  # fmt: skip
        seed=69,
        segments=[(0.0, 5.0, 0.0), (5.0, 15.0, 0.0, -1.5), (15.0, 35.0, 0.0)],
    )
    # one structure across the track: a box with a sphere on its roof, a 14 m gap, a
    # cylinder and a hemisphere touching it; the gap is 1 m west of the track
    out["cluster_mixed"] = course(
        "cluster-mixed",
        "hexagon -> column -> hexagon; a box with a sphere on its roof, a 14 m gap, a "
        "cylinder and a hemisphere touching it, under a 40 m ceiling",
        40.0,
        HEXAGON,
        [
            box("block", -20.0, 160.0, 12.0, 8.0, 30.0),
            sphere("on the roof", (-20.0, 160.0, 36.0), 8.0),
            tree("tower", 14.0, 160.0, 8.0, 35.0),
            {
                "kind": "hemisphere",
                "name": "mound",
                "x_m": 36.0,
                "y_m": 160.0,
                "z_m": 0.0,
                "radius_m": 14.0,
            },
        ],  # fmt: skip
        seed=70,
        phases=column_phases(6.0, 32.0, 40.0),
        workspace={"z_max_m": 40.0},
    )
    out["single_uav"] = course(
        "single-uav",
        "one UAV through a thin wall's window while a 6 m sphere crosses behind the wall",
        35.0,
        [[0.0, 0.0, 0.0]],
        [
            window_wall("wall", 150.0, -40.0, 40.0, 0.5, 30.0, (34.0, 46.0, 9.0, 21.0)),
            sphere("crosser", (-60.0, 175.0, 15.0), 6.0, (3.0, 0.0, 0.0)),
        ],
        seed=71,
    )
    out["headon_grid_12"] = course(
        "headon-grid-12",
        "12 UAVs in a 3 x 4 grid; a 12 m sphere head-on at 8 m/s, 4 m off the track",
        30.0,
        grid(3, 4, 10.0),
        [sphere("oncoming", (4.0, 330.0, 15.0), 12.0, (0.0, -8.0, 0.0))],
        seed=72,
    )
    return out


def fifth_round() -> dict[str, dict[str, Any]]:
    """The fifth round (see the module docstring)."""
    out = {}
    # a 16 m window in a 1 m wall at y = 170 m; a 20 m door (a box moving east at 1.5 m/s in
    # front of the wall) covers it at the start and clears it (and its protection zone) at
    # t = 14 s; the column's head reaches the wall at about 19 s
    out["sliding_door"] = course(
        "sliding-door",
        "hexagon -> column -> hexagon; a door slides off the only window of a wall while the "
        "column approaches it",
        40.0,
        HEXAGON,
        [
            window_wall("wall", 170.0, -60.0, 60.0, 1.0, 35.0, (53.0, 67.0, 8.0, 22.0)),
            {**slab("door", -1.0, 166.5, 10.0, 1.0, 5.0, 25.0), "velocity_mps": [1.5, 0.0, 0.0]},
        ],
        seed=81,
        phases=column_phases(6.0, 32.0, 40.0),
        workspace={"z_max_m": 40.0},
    )
    # a floating yawed box (an airship, 30 m x 10 m x 10 m) crossing the track from the east
    # at 4 m/s, at the flight level; its centre is on the track at t = 20 s (y = 160 m)
    out["crossing_box"] = course(
        "crossing-box",
        "hexagon; a floating box yawed 30 deg (30 m x 10 m x 10 m) crosses the track at 4 m/s",
        35.0,
        HEXAGON,
        [
            {
                **slab("airship", 80.0, 160.0, 15.0, 5.0, 10.0, 20.0),
                "yaw_deg": 30.0,
                "velocity_mps": [-4.0, 0.0, 0.0],
            }
        ],  # fmt: skip
        seed=82,
    )
    zig = [(4.0 * i, 4.0 * (i + 1), 10.0 if i % 2 else -10.0) for i in range(1, 9)]
    out["zigzag_trees"] = course(
        "zigzag-trees",
        "hexagon; the leader zig-zags at +-10 deg/s every 4 s through trees",
        36.0,
        HEXAGON,
        [
            tree("z1", -8.0, 60.0, 2.5, INF),
            tree("z2", 12.0, 95.0, 3.0, INF),
            tree("z3", -2.0, 130.0, 2.0, INF),
            tree("z4", -25.0, 160.0, 3.0, INF),
            tree("z5", 10.0, 190.0, 2.5, INF),
            tree("z6", -12.0, 230.0, 3.0, INF),
        ],  # fmt: skip
        seed=83,
        segments=[(0.0, 4.0, 0.0), *zig],
    )
    # ground 0, ceiling 9 m: the UAVs' centres may use 2-7 m; the hexagon at 5 m +-1.5 m
    out["low_band"] = course(
        "low-band",
        "hexagon at 5 m under a 9 m ceiling (a 5 m band for the centres) through trees and "
        "over a 2.5 m box on the track",
        35.0,
        HEXAGON,
        [
            tree("l1", 9.0, 70.0, 2.5, INF),
            tree("l2", -10.0, 110.0, 3.0, INF),
            box("low block", 0.0, 160.0, 8.0, 5.0, 2.5),
            tree("l3", 14.0, 200.0, 2.0, INF),
        ],  # fmt: skip
        seed=84,
        altitude=5.0,
        workspace={"z_max_m": 9.0},
    )
    out["grid_16_trees"] = course(
        "grid-16-trees",
        "16 UAVs in a 4 x 4 grid 7 m apart through trees 16-20 m apart",
        35.0,
        grid(4, 4, 7.0),
        [
            tree("g1", -16.0, 80.0, 2.0, INF),
            tree("g2", 2.0, 90.0, 2.5, INF),
            tree("g3", 19.0, 84.0, 2.0, INF),
            tree("g4", -9.0, 140.0, 3.0, INF),
            tree("g5", 10.0, 150.0, 2.0, INF),
            tree("g6", -2.0, 200.0, 2.5, INF),
        ],  # fmt: skip
        seed=85,
    )
    # a letterbox: a floating slab from 19 m to the 35 m ceiling over the track for 40 m,
    # a 10 m block under it: the passage is 12-17 m for the centres (hexagon 13.5-16.5 m)
    out["letterbox"] = course(
        "letterbox",
        "hexagon; a 5 m high letterbox between a block up to 10 m and a slab from 19 m to the "
        "ceiling, 40 m deep and 120 m wide",
        35.0,
        HEXAGON,
        [
            slab("upper slab", 0.0, 160.0, 60.0, 20.0, 19.0, 35.0),
            slab("lower block", 0.0, 160.0, 60.0, 20.0, 0.0, 10.0),
        ],
        seed=86,
        workspace={"z_max_m": 35.0},
    )
    # a 10 m sphere overtakes at 12 m/s on the track (it catches the hexagon at ~9 s) while
    # the column has to reach the window of a wall at y = 200 m
    out["chased_to_window"] = course(
        "chased-to-window",
        "hexagon -> column -> hexagon; a 10 m sphere overtakes on the track at 12 m/s before "
        "the only window of a wall",
        40.0,
        HEXAGON,
        [
            sphere("chaser", (0.0, -50.0, 15.0), 10.0, (0.0, 12.0, 0.0)),
            window_wall("wall", 200.0, -60.0, 60.0, 1.0, 35.0, (53.0, 67.0, 8.0, 22.0)),
        ],
        seed=87,
        phases=column_phases(8.0, 35.0, 40.0),
        workspace={"z_max_m": 40.0},
    )
    # relative to the leader the sphere falls straight down onto it (same north speed)
    out["anvil"] = course(
        "anvil",
        "hexagon; an 8 m sphere flies with the swarm and falls onto it at 4 m/s from 60 m",
        30.0,
        HEXAGON,
        [sphere("anvil", (0.0, 0.0, 60.0), 8.0, (0.0, 8.0, -4.0))],
        seed=88,
    )
    out["slow_leader_window"] = course(
        "slow-leader-window",
        "hexagon -> column -> hexagon at 5.5 m/s (v_min 5 m/s); the only window 10 m off the track",
        45.0,
        HEXAGON,
        [window_wall("wall", 110.0, -60.0, 60.0, 1.0, 35.0, (63.0, 77.0, 8.0, 22.0))],
        seed=89,
        speed=5.5,
        phases=column_phases(5.0, 35.0, 45.0),
        workspace={"z_max_m": 40.0},
    )
    # a funnel of two 40 m buildings yawed +-20 deg narrowing to a 24 m exit at y = 170 m
    out["funnel"] = course(
        "funnel",
        "hexagon; two buildings yawed +-20 deg form a funnel narrowing to a 24 m exit",
        35.0,
        HEXAGON,
        [
            box(
                "west wing",
                -12.0 - 3.0 - 20.0 * math.sin(math.radians(20.0)),
                150.0,
                3.0,
                21.0,
                30.0,
                -20.0,
            ),
            box(
                "east wing",
                12.0 + 3.0 + 20.0 * math.sin(math.radians(20.0)),
                150.0,
                3.0,
                21.0,
                30.0,
                20.0,
            ),
        ],  # fmt: skip
        seed=90,
        workspace={"z_max_m": 40.0},
    )
    out["ring_24"] = course(
        "ring-24",
        "24 UAVs in a 40 m ring through sparse trees and a 10 m sphere head-on at 5 m/s",
        35.0,
        ring(24, 40.0),
        [
            tree("s1", -30.0, 110.0, 3.0, INF),
            tree("s2", 25.0, 140.0, 2.5, INF),
            tree("s3", 0.0, 190.0, 3.0, INF),
            sphere("oncoming", (6.0, 320.0, 15.0), 10.0, (0.0, -5.0, 0.0)),
        ],  # fmt: skip
        seed=91,
    )
    # an unlimited 6 m cell from ahead-right at 45 deg, 5 m/s; on the track at t = 18 s
    out["diagonal_mover"] = course(
        "diagonal-mover",
        "hexagon; an unlimited 6 m cell crosses the track diagonally from ahead-right at 5 m/s",
        35.0,
        HEXAGON,
        [
            {
                "kind": "cylinder",
                "name": "diagonal",
                "x_m": 18.0 * 5.0 / math.sqrt(2.0),
                "y_m": 144.0 + 18.0 * 5.0 / math.sqrt(2.0),
                "radius_m": 6.0,
                "height_m": INF,
                "velocity_mps": [-5.0 / math.sqrt(2.0), -5.0 / math.sqrt(2.0), 0.0],
            }
        ],  # fmt: skip
        seed=92,
    )
    return out


def sixth_round() -> dict[str, dict[str, Any]]:
    """The sixth round (see the module docstring)."""
    out = {}
    out["dead_end"] = course(
        "dead-end",
        "hexagon; a wall across the whole workspace up to the ceiling, no opening: the swarm "
        "must turn back",
        50.0,
        HEXAGON,
        [
            {
                "kind": "wall",
                "name": "dead end",
                "x0_m": -120.0,
                "y0_m": 180.0,
                "x1_m": 120.0,
                "y1_m": 180.0,
                "thickness_m": 1.0,
                "z_min_m": 0.0,
                "z_max_m": 40.0,
                "openings": [],
            }
        ],  # fmt: skip
        seed=101,
        workspace={"x_min_m": -120.0, "x_max_m": 120.0, "z_max_m": 40.0},
    )
    # a wall of two touching parts at y = 150 m: the west part (x = -60 ... 20) has four 3 m
    # windows at x = -8 ... 7 (1 m of wall between them), the east part (x = 20 ... 60) the
    # passable 16 m window at x = 30 ... 46
    small = [
        {"start_m": 52.0 + 4.0 * i, "end_m": 55.0 + 4.0 * i, "z_min_m": 13.5, "z_max_m": 16.5}
        for i in range(4)
    ]
    part = {"kind": "wall", "y0_m": 150.0, "y1_m": 150.0, "thickness_m": 1.0, "z_min_m": 0.0,
            "z_max_m": 35.0}  # fmt: skip
    out["sieve"] = course(
        "sieve",
        "hexagon -> column -> hexagon; four 3 m windows on the track (too small for a UAV "
        "with its protection radius) and one 16 m window 30 m to the east",
        45.0,
        HEXAGON,
        [
            {**part, "name": "sieve west", "x0_m": -60.0, "x1_m": 20.0, "openings": small},
            {
                **part,
                "name": "sieve east",
                "x0_m": 20.0,
                "x1_m": 60.0,
                "openings": [{"start_m": 10.0, "end_m": 26.0, "z_min_m": 8.0, "z_max_m": 22.0}],
            },
        ],  # fmt: skip
        seed=102,
        phases=column_phases(5.0, 36.0, 45.0),
        workspace={"z_max_m": 38.0},
    )
    out["v_walls"] = course(
        "v-walls",
        "hexagon -> column -> hexagon; two thin walls converge in a V to a 9 m gap on the track",
        40.0,
        HEXAGON,
        [
            {
                "kind": "wall",
                "name": "west arm",
                "x0_m": -80.0,
                "y0_m": 110.0,
                "x1_m": -4.5,
                "y1_m": 190.0,
                "thickness_m": 0.5,
                "z_min_m": 0.0,
                "z_max_m": 30.0,
                "openings": [],
            },
            {
                "kind": "wall",
                "name": "east arm",
                "x0_m": 80.0,
                "y0_m": 110.0,
                "x1_m": 4.5,
                "y1_m": 190.0,
                "thickness_m": 0.5,
                "z_min_m": 0.0,
                "z_max_m": 30.0,
                "openings": [],
            },
        ],  # fmt: skip
        seed=103,
        phases=column_phases(4.0, 32.0, 40.0),
        workspace={"z_max_m": 34.0},
    )
    out["mixed_yawed_12"] = course(
        "mixed-yawed-12",
        "12 UAVs in a 3 x 4 grid through yawed buildings, floating spheres, domes and trees",
        40.0,
        grid(3, 4, 8.0),
        [
            box("block a", -28.0, 80.0, 8.0, 5.0, 30.0, 25.0),
            box("block b", 30.0, 120.0, 6.0, 10.0, 22.0, -35.0),
            sphere("float a", (4.0, 140.0, 18.0), 6.0),
            tree("tree a", -8.0, 105.0, 2.5, INF),
            {
                "kind": "hemisphere",
                "name": "dome a",
                "x_m": -18.0,
                "y_m": 175.0,
                "z_m": 0.0,
                "radius_m": 11.0,
            },
            box("block c", 14.0, 205.0, 5.0, 5.0, 40.0, 45.0),
            sphere("float b", (-10.0, 235.0, 12.0), 5.0),
            tree("tree b", 32.0, 250.0, 3.0, 25.0),
        ],  # fmt: skip
        seed=104,
        workspace={"z_max_m": 45.0},
    )
    out["convoy"] = course(
        "convoy",
        "hexagon; a 6 m sphere on the track at the flight level flies north at 7 m/s, 30 m "
        "ahead (overtaken at 1 m/s)",
        60.0,
        HEXAGON,
        [sphere("convoy", (0.0, 30.0, 15.0), 6.0, (0.0, 7.0, 0.0))],
        seed=105,
    )
    movers = []
    for i in range(8):
        t = 8.0 + 3.0 * i  # on the track (x = 0, y = 8 t) at t
        ang = math.radians(22.5 + 45.0 * i)  # where it comes from, clockwise from north
        speed = 3.0 + (i % 5)
        ux, uy = math.sin(ang), math.cos(ang)
        r = 4.0 + (i % 3) * 2.0
        z = 15.0 + (-3.0 if i % 2 else 3.0)
        at = (speed * t * ux, 8.0 * t + speed * t * uy, z)  # t s before it is on the track
        movers.append(sphere(f"mover {i + 1}", at, r, (-speed * ux, -speed * uy, 0.0)))
    out["eight_movers"] = course(
        "eight-movers",
        "hexagon; eight spheres from eight directions at 3-7 m/s cross the track where the "
        "hexagon is, between 8 s and 29 s",
        40.0,
        HEXAGON,
        movers,
        seed=106,
    )
    out["staircase"] = course(
        "staircase",
        "hexagon; three buildings on the track, 10, 20 and 30 m tall, under a 45 m ceiling",
        45.0,
        HEXAGON,
        [
            box("step 1", 0.0, 100.0, 10.0, 5.0, 10.0),
            box("step 2", 0.0, 150.0, 10.0, 5.0, 20.0),
            box("step 3", 0.0, 200.0, 10.0, 5.0, 30.0),
        ],
        seed=107,
        workspace={"z_max_m": 45.0},
    )
    out["near_wall_start"] = course(
        "near-wall-start",
        "column; a wall 30 m ahead whose only window (12 m x 14 m) is 6 m to the side of the track",
        25.0,
        COLUMN,
        [window_wall("wall", 48.0, -50.0, 50.0, 1.0, 35.0, (50.0, 62.0, 8.0, 22.0))],
        seed=108,
        workspace={"z_max_m": 38.0},
    )
    return out


def across(name: str, y0: float, y1: float, x0: float, x1: float, top: float = 40.0):
    """A 1 m wall without an opening from (x0, y0) to (x1, y1), from the ground to ``top``."""
    return {
        "kind": "wall", "name": name, "x0_m": x0, "y0_m": y0, "x1_m": x1, "y1_m": y1,
        "thickness_m": 1.0, "z_min_m": 0.0, "z_max_m": top, "openings": [],
    }  # fmt: skip


def seventh_round() -> dict[str, dict[str, Any]]:
    """The seventh round (see the module docstring)."""
    out = {}
    wide = {"x_min_m": -150.0, "x_max_m": 150.0, "z_max_m": 40.0}
    out["dead_end_12"] = course(
        "dead-end-12",
        "12 UAVs in a 3 x 4 grid; a wall across the whole workspace up to the ceiling",
        50.0,
        grid(3, 4, 8.0),
        [across("dead end", 180.0, 180.0, -150.0, 150.0)],
        seed=111,
        workspace=wide,
    )
    out["dead_end_yawed"] = course(
        "dead-end-yawed",
        "hexagon; a wall without an opening yawed 26.6 deg across the whole workspace",
        50.0,
        HEXAGON,
        [across("dead end", 140.0, 260.0, -120.0, 120.0)],
        seed=112,
        workspace={"x_min_m": -120.0, "x_max_m": 120.0, "z_max_m": 40.0},
    )
    out["dead_end_low"] = course(
        "dead-end-low",
        "hexagon; a dead end under a 24 m ceiling",
        45.0,
        HEXAGON,
        [across("dead end", 160.0, 160.0, -150.0, 150.0, 24.0)],
        seed=113,
        workspace={"x_min_m": -150.0, "x_max_m": 150.0, "z_max_m": 24.0},
    )
    out["dead_end_mover"] = course(
        "dead-end-mover",
        "hexagon; a dead end and a 6 m sphere coming from it head-on at 4 m/s, 20 m east of "
        "the track",
        50.0,
        HEXAGON,
        [
            across("dead end", 200.0, 200.0, -150.0, 150.0),
            sphere("mover", (20.0, 190.0, 15.0), 6.0, (0.0, -4.0, 0.0)),
        ],
        seed=114,
        workspace=wide,
    )
    out["box_canyon"] = course(
        "box-canyon",
        "hexagon; a canyon 120 m wide and 180 m deep, open toward the swarm, up to the ceiling",
        55.0,
        HEXAGON,
        [
            across("west side", 60.0, 240.0, -60.0, -60.0),
            across("east side", 60.0, 240.0, 60.0, 60.0),
            across("back", 240.0, 240.0, -60.0, 60.0),
        ],
        seed=115,
        workspace={"z_max_m": 40.0},
    )
    out["dead_end_ring_20"] = course(
        "dead-end-ring-20",
        "20 UAVs in a 25 m ring; a wall across the whole workspace up to the ceiling",
        50.0,
        ring(20, 25.0),
        [across("dead end", 200.0, 200.0, -150.0, 150.0)],
        seed=116,
        workspace=wide,
    )
    out["dead_end_fast"] = course(
        "dead-end-fast",
        "hexagon at 11 m/s; a wall across the whole workspace up to the ceiling",
        45.0,
        HEXAGON,
        [across("dead end", 250.0, 250.0, -150.0, 150.0)],
        seed=117,
        speed=11.0,
        workspace=wide,
    )
    out["corner_exit"] = course(
        "corner-exit",
        "hexagon; a wall across the track from the workspace's west side to x = 60 m; the way "
        "on is round its east end",
        50.0,
        HEXAGON,
        [across("wall", 180.0, 180.0, -150.0, 60.0)],
        seed=118,
        workspace=wide,
    )
    return out


def main(out: Path = HERE) -> list[Path]:
    """Check and write every course into ``out``; returns the files written."""
    written = []
    for stem, table in courses().items():
        scenario_from_table(table, stem)  # every value checked before anything is written
        path = out / f"{stem}.toml"
        head = f"# {table['scenario']['description']}\n# written by make_courses.py"
        path.write_text(table_to_toml(table, head), encoding="utf-8")
        written.append(path)
    return written


if __name__ == "__main__":
    for p in main():
        print(p)

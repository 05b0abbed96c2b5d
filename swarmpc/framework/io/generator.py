"""Seeded generator of large swarm scenarios (``swarmpc scenario generate``).

:func:`generate_scenario` returns the TOML-shaped table of a scenario (the format
:func:`swarmpc.framework.io.scenario.scenario_from_dict` reads, already validated by it) and
:func:`generate_scenario_text` its TOML text. The same arguments and seed give the identical
text on every run. Everything below is in SI units; angles in degrees as in the TOML format;
``R^p`` is the protection radius of the default
:class:`~swarmpc.framework.core.settings.MPCSettings` (2 m, Table 7), which the generated
scenario uses.

World frame and leader
    The virtual leader starts at ``(0, 0, altitude_m)`` with yaw ``heading_deg`` (default
    90 deg: towards +X; yaw is measured from +Y towards +X, eq. 3) and flies at the constant
    speed ``speed_mps`` (default 10 m/s, inside the model's [5, 15] m/s) at constant altitude
    (climb rate 0) for ``duration_s`` (default 60 s, sample period ``dt_s`` = 0.5 s). It has
    three segments (Table 3 format): straight, a gentle turn of ``turn_deg`` over the window
    ``turn_window`` (default 40 %-60 % of the mission, boundaries rounded to whole samples),
    straight. ``turn_deg = None`` (default) draws the turn uniformly from ``[-T, T]`` with
    ``T = min(max_turn_deg, cap)``; ``cap`` keeps the formation flyable: the turn rate ``w``
    satisfies ``|w| <= 0.5 * dpsi_max`` (Table 5: 10 deg/s) and ``|w| * r_max <= 0.5 *
    min(v_max - v, v - v_min)``, where ``r_max`` is the largest slot distance from the leader
    over all phases, so that every slot's speed ``|v + w x r|`` stays inside the middle half of
    the model's speed band. The leader's yaw stays inside the model's yaw bounds [0, 360] deg.
    An explicit ``turn_deg`` outside these limits is refused.

Formation (Table 4 format, leader body frame: x right, y ahead, z up; eq. 6)
    N slots, all at the leader's altitude (``z_rd = 0``), on one of three lattices of pitch
    ``s = slot_spacing_m`` (default 10 m):

    * ``"wedge"``: a filled triangle with its apex on the leader, rows behind it; row ``r``
      (``r = 0, 1, ...``) holds ``r + 1`` slots at ``x = (j - r / 2) s``, ``y = -r h`` with
      ``h = s sqrt(3) / 2`` rounded up to the millimetre (a hexagonal packing: every pair of
      slots is at least ``s`` apart). The last row is filled from its centre outwards.
    * ``"grid"``: ``c = ceil(sqrt(N))`` columns at ``x = (j - (c - 1) / 2) s`` and rows at
      ``y = -i s`` (front row through the leader); the last row is centred.
    * ``"ring"``: concentric rings around the leader, ring ``j`` at radius ``j s`` holding up
      to ``6 j`` slots spread evenly from ahead (``2 j s sin(pi / (6 j)) >= s``: every pair
      is at least ``s`` apart), inner rings first; N = 1 is the leader's position. Six UAVs
      make the hexagon of radius s.

    ``shapes`` (default ``("wedge", "grid")``) lists one lattice per phase; the mission is cut
    into equal phases (boundaries rounded to whole samples), so the default reconfigures at
    mid-mission (30 s). UAV ``i`` takes slot ``i`` of the first phase; at each change the
    UAVs are assigned to the new slots minimising the summed squared slot displacement
    (:func:`scipy.optimize.linear_sum_assignment`, deterministic).

Initial states (Table 2 format)
    UAV ``i`` starts at its first-phase slot (eq. 6 at t = 0) plus a seeded jitter: uniform in
    a horizontal disc of radius ``jitter_m`` (default 1 m) and uniform in ``[-jitter_m,
    jitter_m]`` vertically, rounded to the millimetre; speed = the leader's, yaw = the
    leader's, vertical speed 0 (inside the model bounds). The parameters must satisfy
    ``slot_spacing_m - 2 jitter_m - 0.002 >= 2 R^p + separation_margin_m`` (default margin
    1 m: 10 - 2 - 0.002 >= 5), which guarantees that no two UAVs start closer than
    ``2 R^p + separation_margin_m`` (rounding moves a point by less than 1 mm); and
    ``altitude_m - jitter_m > R^p`` (no UAV starts with its envelope in the ground).

Obstacles (Table 6 format)
    ``M`` obstacles; each one's kind is drawn uniformly from ``obstacle_kinds`` (default all
    four: ``"sphere"``, ``"cylinder"`` (finite, on z = 0), ``"infinite_cylinder"`` (a
    thunderstorm cell, ``height_m = inf``) and ``"hemisphere"`` (base centre on z = 0)), then
    its size and position are drawn until it satisfies the rules below (at most
    ``MAX_PLACEMENT_ATTEMPTS`` draws per obstacle, else the generator refuses with a message).
    Sizes (m, uniform in the ranges, rounded to the centimetre):

    ========================  ==================================  ==================
    kind                      size                                default range (m)
    ========================  ==================================  ==================
    sphere                    ``sphere_radius_m``                 8 - 25
                              centre altitude ``altitude_m + u * radius``, u in [-0.5, 0.5]
    cylinder                  ``cylinder_radius_m``               8 - 25
                              ``cylinder_height_m``               15 - 50
    infinite_cylinder         ``infinite_cylinder_radius_m``      8 - 25
    hemisphere                ``hemisphere_radius_m``             32 - 45
    ========================  ==================================  ==================

    Sizes are rounded after the draw and the rules below are checked on the rounded values.
    Cylinders of 15-50 m stand below or above the default 30 m flight level (leap over or
    bypass); hemisphere radii exceed it, so every hemisphere reaches the formation's altitude.

    Position: a leader time ``t`` uniform in ``obstacle_track`` (default 25 %-95 % of the
    mission) and a signed cross-track offset ``d`` uniform in ``[-(W + radius), W + radius]``,
    ``W`` = the widest slot's ``|x_rd|`` over all phases + ``corridor_margin_m`` (default
    20 m), so that the obstacle's footprint reaches into the band of half-width ``W`` around
    the leader's path; the centre is the leader's position at ``t`` moved ``d`` to its right
    (the leader's body x axis of eq. 6). The obstacle is kept only if

    1. **corridor rule** (the leader's corridor is never blocked outright): its signed distance
       (the obstacle's own ``sdf``, 3-D) to every point of the leader's path over
       ``[0, duration_s]`` is ``>= leader_clearance_m`` (default 5 m = R^p + 3 m). The path is
       the piecewise-linear one through the leader's samples (what the leader flies under the
       sample-and-hold convention of :mod:`swarmpc.framework.mission.leader`); it is checked on
       points at most ``PATH_CHECK_STEP_M`` = 0.25 m apart against ``leader_clearance_m + 0.125`` m,
       so the bound holds on the whole path (a signed distance is 1-Lipschitz);
    2. **start rule**: its signed distance to every UAV's initial position and to every
       first-phase slot at t = 0 is ``>= start_clearance_m`` (default 5 m = R^p + 3 m);
    3. **gap rule**: its horizontal footprint (the disc of its radius) is at least
       ``obstacle_gap_m`` (default 5 m = 2 R^p + 1 m) from every earlier obstacle's footprint
       (``None``: obstacles may overlap).

    The rules keep the leader's centreline, not the whole formation, clear: the outer slots
    run into obstacles and the UAVs must avoid them locally (that is what the field is for).

Randomness
    One :class:`numpy.random.SeedSequence` (``seed``) spawns three independent generators:
    jitter, turn, obstacles. The scenario's own ``[scenario] seed`` (the solver's seed) is the
    same ``seed``. Limits: ``1 <= N <= MAX_UAVS`` (1000), ``0 <= M <= MAX_OBSTACLES`` (200),
    ``0 <= seed < 2**63``. Bad arguments raise :class:`ConfigurationError` naming the
    argument (the CLI prints it as one line with the option's name and exits with code 2).

Shared pieces
    The lattices, the slot reassignment, the UAV placement, the corridor and start rules and
    the rejection sampling live in :mod:`swarmpc.framework.io.courses.layout`; they also build
    the course families of :mod:`swarmpc.framework.io.courses`.

Examples
--------
>>> from swarmpc.framework.io.generator import generate_scenario_text
>>> text = generate_scenario_text(12, 3, seed=1)  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import (
    check_count,
    check_finite,
    check_names,
    check_pair,
    make_params,
    set_field,
)
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.courses.layout import (
    LATTICES,
    MAX_PLACEMENT_ATTEMPTS,
    Corridor,
    check_duration,
    check_start_geometry,
    default_model,
    formation_phases,
    lattice_offsets,
    leader_table,
    place_by_rejection,
    place_uavs,
    virtual_leader,
)
from swarmpc.framework.io.scenario import dump_scenario, scenario_from_dict, scenario_to_dict
from swarmpc.framework.mission.leader import VirtualLeader

__all__ = [
    "LATTICES",
    "MAX_OBSTACLES",
    "MAX_UAVS",
    "OBSTACLE_KINDS",
    "GeneratorParams",
    "generate_scenario",
    "generate_scenario_text",
    "lattice_offsets",
]

#: largest swarm the generator builds
MAX_UAVS = 1000
#: largest obstacle field the generator builds
MAX_OBSTACLES = 200
#: obstacle kinds the generator draws from (``infinite_cylinder``: a cylinder, height inf)
OBSTACLE_KINDS = ("sphere", "cylinder", "infinite_cylinder", "hemisphere")
#: share of the speed headroom a turn may use at the outermost slot
TURN_SPEED_FRACTION = 0.5
#: share of the model's yaw-rate limit the leader's turn may use
TURN_RATE_FRACTION = 0.5
#: rounding of generated sizes and centres (decimals of a metre)
_SIZE_DECIMALS = 2


# --------------------------------------------------------------------------- parameters


@dataclasses.dataclass(frozen=True, kw_only=True)
class GeneratorParams:
    """Every tunable of the generator, with its default (see the module docstring).

    Parameters
    ----------
    slot_spacing_m
        Lattice pitch s (m), default 10.
    jitter_m
        Radius of the initial-position jitter (m), default 1.
    separation_margin_m
        Required initial separation beyond 2 R^p (m), default 1.
    shapes
        One lattice name per formation phase (``"wedge"``, ``"grid"``, ``"ring"``), default
        ``("wedge", "grid")``.
    speed_mps, heading_deg, altitude_m
        Leader speed (m/s, default 10), initial yaw (deg, default 90, in [0, 360)), altitude
        (m, default 30).
    duration_s, dt_s
        Mission length and sample period (s), defaults 60 and 0.5.
    turn_deg
        Leader turn (deg, positive from +Y towards +X); None (default) draws it.
    max_turn_deg
        Bound of the drawn turn (deg), default 30.
    turn_window
        Start and end of the turn as fractions of the mission, default (0.4, 0.6).
    obstacle_kinds
        Kinds drawn from, default all of :data:`OBSTACLE_KINDS`.
    sphere_radius_m, cylinder_radius_m, cylinder_height_m, infinite_cylinder_radius_m,
    hemisphere_radius_m
        (low, high) size ranges (m), defaults (8, 25), (8, 25), (15, 50), (8, 25), (32, 45).
    obstacle_track
        Range of the leader time of an obstacle's along-track position, as fractions of the
        mission, default (0.25, 0.95).
    corridor_margin_m
        Half-width of the obstacle band beyond the widest slot (m), default 20.
    leader_clearance_m
        Corridor rule: clearance of every obstacle from the leader's path (m, > R^p),
        default 5.
    start_clearance_m
        Start rule: clearance from initial positions and first slots (m, > R^p), default 5.
    obstacle_gap_m
        Gap rule between footprints (m, >= 0) or None, default 5.
    """

    slot_spacing_m: float = 10.0
    jitter_m: float = 1.0
    separation_margin_m: float = 1.0
    shapes: tuple[str, ...] = ("wedge", "grid")
    speed_mps: float = 10.0
    heading_deg: float = 90.0
    altitude_m: float = 30.0
    duration_s: float = 60.0
    dt_s: float = 0.5
    turn_deg: float | None = None
    max_turn_deg: float = 30.0
    turn_window: tuple[float, float] = (0.4, 0.6)
    obstacle_kinds: tuple[str, ...] = OBSTACLE_KINDS
    sphere_radius_m: tuple[float, float] = (8.0, 25.0)
    cylinder_radius_m: tuple[float, float] = (8.0, 25.0)
    cylinder_height_m: tuple[float, float] = (15.0, 50.0)
    infinite_cylinder_radius_m: tuple[float, float] = (8.0, 25.0)
    hemisphere_radius_m: tuple[float, float] = (32.0, 45.0)
    obstacle_track: tuple[float, float] = (0.25, 0.95)
    corridor_margin_m: float = 20.0
    leader_clearance_m: float = 5.0
    start_clearance_m: float = 5.0
    obstacle_gap_m: float | None = 5.0

    def __post_init__(self) -> None:
        rp = MPCSettings().protection_radius
        for name in ("slot_spacing_m", "speed_mps", "altitude_m", "duration_s", "dt_s"):
            set_field(self, name, check_finite(self, name, lo=0.0, strict=True))
        for name in ("jitter_m", "separation_margin_m", "corridor_margin_m", "max_turn_deg"):
            set_field(self, name, check_finite(self, name, lo=0.0))
        for name in ("leader_clearance_m", "start_clearance_m"):
            set_field(self, name, check_finite(self, name, lo=rp, strict=True, why="R^p"))
        heading = check_finite(self, "heading_deg", lo=0.0)
        if heading >= 360.0:
            raise ConfigurationError(f"must be in [0, 360) deg, got {heading!r}", "heading_deg")
        set_field(self, "heading_deg", heading)
        if self.turn_deg is not None:
            set_field(self, "turn_deg", check_finite(self, "turn_deg"))
        if self.obstacle_gap_m is not None:
            set_field(self, "obstacle_gap_m", check_finite(self, "obstacle_gap_m", lo=0.0))
        for name in ("turn_window", "obstacle_track"):
            set_field(self, name, check_pair(self, name, 0.0, 1.0))
        for name in (
            "sphere_radius_m",
            "cylinder_radius_m",
            "cylinder_height_m",
            "infinite_cylinder_radius_m",
            "hemisphere_radius_m",
        ):
            set_field(self, name, check_pair(self, name, 0.0, math.inf, strict_lo=True))
        set_field(self, "shapes", check_names(self, "shapes", LATTICES))
        set_field(self, "obstacle_kinds", check_names(self, "obstacle_kinds", OBSTACLE_KINDS))
        self._check_consistency(rp)

    def _check_consistency(self, rp: float) -> None:
        check_duration(self, self.duration_s)
        steps = round(self.duration_s / self.dt_s)
        if len(self.shapes) > steps:
            raise ConfigurationError(
                f"at most one phase per sample ({steps}), got {len(self.shapes)}", "shapes"
            )
        check_start_geometry(self, rp)


# --------------------------------------------------------------------------- formation


def _formation(n: int, p: GeneratorParams, n_steps: int) -> list[dict[str, Any]]:
    n_ph = len(p.shapes)
    bounds = [round(i * n_steps / n_ph) * p.dt_s for i in range(n_ph)] + [p.duration_s]
    return formation_phases(
        [
            (bounds[i], bounds[i + 1], shape, lattice_offsets(shape, n, p.slot_spacing_m))
            for i, shape in enumerate(p.shapes)
        ]
    )


# --------------------------------------------------------------------------- leader


def _turn_window(p: GeneratorParams, n_steps: int) -> tuple[float, float]:
    k0 = round(p.turn_window[0] * n_steps)
    k1 = round(p.turn_window[1] * n_steps)
    if k1 <= k0:
        raise ConfigurationError(
            f"must span at least one sample of dt_s={p.dt_s:g} s, got {p.turn_window!r}",
            "turn_window",
        )
    return k0 * p.dt_s, k1 * p.dt_s


def _turn_limits(p: GeneratorParams, r_max: float, window_s: float) -> tuple[float, float]:
    """Allowed turn range (deg): rate caps of the module docstring and the yaw bounds."""
    model = default_model()
    rate = TURN_RATE_FRACTION * model.dpsi_max
    if r_max > 0.0:
        headroom = min(model.v_max - p.speed_mps, p.speed_mps - model.v_min)
        rate = min(rate, TURN_SPEED_FRACTION * headroom / r_max)
    cap = math.degrees(rate) * window_s
    lo = max(-cap, math.degrees(model.psi_min) - p.heading_deg)
    hi = min(cap, math.degrees(model.psi_max) - p.heading_deg)
    return lo, hi


def _leader(
    p: GeneratorParams, n_steps: int, r_max: float, rng: np.random.Generator
) -> dict[str, Any]:
    t0, t1 = _turn_window(p, n_steps)
    lo, hi = _turn_limits(p, r_max, t1 - t0)
    if p.turn_deg is None:
        lo_d, hi_d = max(lo, -p.max_turn_deg), min(hi, p.max_turn_deg)  # lo_d <= 0 <= hi_d
        turn = min(max(round(float(rng.uniform(lo_d, hi_d)), 2), lo_d), hi_d)
    else:
        turn = p.turn_deg
        if not lo - 1e-9 <= turn <= hi + 1e-9:
            raise ConfigurationError(
                f"must be in [{lo:.4g}, {hi:.4g}] deg for this formation and heading (the "
                "outermost slot's speed must stay inside the model's speed bounds, the turn "
                f"rate below half the yaw-rate limit, the yaw inside [0, 360] deg), got {turn!r}",
                "turn_deg",
            )
    rate = round(turn / (t1 - t0), 9)
    return leader_table(
        p.speed_mps,
        p.heading_deg,
        p.altitude_m,
        [(0.0, t0, 0.0), (t0, t1, rate), (t1, p.duration_s, 0.0)],
    )


# --------------------------------------------------------------------------- UAVs


# --------------------------------------------------------------------------- obstacles


def _draw_obstacle(
    kind: str, p: GeneratorParams, leader: VirtualLeader, half_width: float, rng: Any
) -> dict[str, Any]:
    """One candidate table (sizes first, then position; the draw order is fixed)."""
    ranges = {
        "sphere": p.sphere_radius_m,
        "cylinder": p.cylinder_radius_m,
        "infinite_cylinder": p.infinite_cylinder_radius_m,
        "hemisphere": p.hemisphere_radius_m,
    }
    radius = round(float(rng.uniform(*ranges[kind])), _SIZE_DECIMALS)
    extra = float(rng.uniform(*p.cylinder_height_m)) if kind == "cylinder" else 0.0
    lift = float(rng.uniform(-0.5, 0.5)) if kind == "sphere" else 0.0
    t = float(rng.uniform(*p.obstacle_track)) * p.duration_s
    d = float(rng.uniform(-half_width - radius, half_width + radius))
    x, y, _, psi, _, _ = leader.state_at(t)
    cx = round(x + d * math.cos(psi), _SIZE_DECIMALS) + 0.0  # d to the right (eq. 6)
    cy = round(y - d * math.sin(psi), _SIZE_DECIMALS) + 0.0
    table: dict[str, Any] = {"kind": "cylinder" if kind == "infinite_cylinder" else kind}
    table.update({"x_m": cx, "y_m": cy})
    if kind == "sphere":
        table["z_m"] = round(p.altitude_m + lift * radius, _SIZE_DECIMALS)
    elif kind == "hemisphere":
        table["z_m"] = 0.0
    table["radius_m"] = radius
    if kind == "cylinder":
        table["height_m"] = round(extra, _SIZE_DECIMALS)
    elif kind == "infinite_cylinder":
        table["height_m"] = math.inf
    return table


_LABELS = {
    "sphere": "sphere",
    "cylinder": "cylinder",
    "infinite_cylinder": "thunderstorm cell",
    "hemisphere": "hemisphere",
}


def _obstacles(
    m: int,
    p: GeneratorParams,
    leader: VirtualLeader,
    n_steps: int,
    start_points: np.ndarray,
    half_width: float,
    rng: np.random.Generator,
) -> list[dict[str, Any]]:
    corridor = Corridor(leader, n_steps, start_points, p.leader_clearance_m, p.start_clearance_m)
    kinds: list[str] = []

    def drawer(j: int) -> Callable[[], dict[str, Any]]:
        kinds.append(p.obstacle_kinds[int(rng.integers(len(p.obstacle_kinds)))])

        def draw() -> dict[str, Any]:
            table = _draw_obstacle(kinds[j], p, leader, half_width, rng)
            return {"kind": table["kind"], "name": f"{_LABELS[kinds[j]]} {j + 1}", **table}

        return draw

    def refuse(j: int) -> ConfigurationError:
        return ConfigurationError(
            f"could not place obstacle {j + 1} of {m} ({kinds[j]}) by the corridor, start and "
            f"gap rules in {MAX_PLACEMENT_ATTEMPTS} draws: the field is too crowded; use "
            "fewer obstacles (or, from Python, a longer duration_s or smaller size ranges)",
            "n_obstacles",
        )

    return place_by_rejection(m, drawer, corridor.with_gap(p.obstacle_gap_m), refuse)


# --------------------------------------------------------------------------- public API


def _raw(n_uav: int, n_obstacles: int, seed: int, p: GeneratorParams) -> dict[str, Any]:
    n_steps = round(p.duration_s / p.dt_s)
    rng_jitter, rng_turn, rng_obst = (
        np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(3)
    )
    formation = _formation(n_uav, p, n_steps)
    offsets = np.array([ph["offsets_m"] for ph in formation])  # (phases, n, 3)
    r_max = float(np.max(np.hypot(offsets[..., 0], offsets[..., 1])))
    leader_table = _leader(p, n_steps, r_max, rng_turn)
    leader = virtual_leader(leader_table, p.dt_s)
    uavs, start_points = place_uavs(
        leader.initial, offsets[0], p.jitter_m, p.speed_mps, p.heading_deg, rng_jitter
    )
    half_width = float(np.max(np.abs(offsets[..., 0]))) + p.corridor_margin_m
    obstacles = _obstacles(n_obstacles, p, leader, n_steps, start_points, half_width, rng_obst)
    name = f"generated-n{n_uav}-m{n_obstacles}-s{seed}"
    return {
        "scenario": {
            "name": name,
            "description": (
                f"generated: {n_uav} UAVs ({' then '.join(p.shapes)}), {n_obstacles} "
                f"obstacles, seed {seed} (swarmpc.framework.generator)"
            ),
            "duration_s": p.duration_s,
            "dt_s": p.dt_s,
            "seed": seed,
        },
        "leader": leader_table,
        "uavs": uavs,
        "formation": formation,
        "obstacles": obstacles,
    }


def _build(
    n_uav: Any, n_obstacles: Any, seed: Any, params: Mapping[str, Any]
) -> tuple[Any, GeneratorParams]:
    """The validated :class:`~swarmpc.framework.io.scenario.Scenario` and the parameters."""
    n = check_count(n_uav, "n_uav", 1, MAX_UAVS)
    m = check_count(n_obstacles, "n_obstacles", 0, MAX_OBSTACLES)
    s = check_count(seed, "seed", 0, 2**63 - 1, "2**63 - 1")
    p = make_params(GeneratorParams, params)
    return scenario_from_dict(_raw(n, m, s, p), "generated scenario"), p


def generate_scenario(
    n_uav: int, n_obstacles: int = 0, seed: int = 0, **params: Any
) -> dict[str, Any]:
    """The table of a generated scenario (see the module docstring for every rule).

    Parameters
    ----------
    n_uav
        Number of UAVs N, ``1 <= N <= MAX_UAVS``.
    n_obstacles
        Number of obstacles M, ``0 <= M <= MAX_OBSTACLES``.
    seed
        Generator seed, ``0 <= seed < 2**63``; also the scenario's run seed.
    **params
        Any field of :class:`GeneratorParams` (each has a documented default).

    Returns
    -------
    dict
        The TOML-shaped table (``scenario_to_dict`` of the validated scenario: every section
        written out, the default model, MPC settings and solver included); ``load_scenario``
        / ``scenario_from_dict`` accept it.

    Raises
    ------
    ConfigurationError
        A bad argument (the path names it: ``n_uav``, ``n_obstacles``, ``seed`` or the
        parameter), or an obstacle field too crowded to place (path ``n_obstacles``).
    """
    return scenario_to_dict(_build(n_uav, n_obstacles, seed, params)[0])


def generate_scenario_text(n_uav: int, n_obstacles: int = 0, seed: int = 0, **params: Any) -> str:
    """TOML text of :func:`generate_scenario` (identical for identical arguments).

    The text is :func:`~swarmpc.framework.io.scenario.dump_scenario` of the scenario after a
    comment header naming the command that reproduces it (and any non-default parameter).
    """
    scenario, p = _build(n_uav, n_obstacles, seed, params)
    extra = ", ".join(f"{k}={params[k]!r}" for k in sorted(params))
    header = [
        f"# Generated by `swarmpc scenario generate --uavs {n_uav} --obstacles {n_obstacles} "
        f"--seed {seed}`",
        "# (swarmpc.framework.generator: lattice, leader path, obstacle rules and size ranges are",
        "# documented in its module docstring). Obstacles keep >= "
        f"{p.leader_clearance_m:g} m from the leader's path.",
    ]
    if extra:
        header.append(f"# Non-default generator parameters: {extra}")
    return "\n".join(header) + "\n" + dump_scenario(scenario)

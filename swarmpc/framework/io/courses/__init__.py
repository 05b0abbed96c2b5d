"""Seeded course families (``swarmpc scenario generate --family NAME``).

:func:`course_table` builds the TOML-shaped table of a course, :func:`generate_course`
returns it validated by the scenario loader (every section written out) and
:func:`generate_course_text` its TOML text; the same family, swarm size, seed and parameters
give the identical text on every run. Units: metres, seconds, degrees as in the TOML format.
R^p is the protection radius (``protection_radius_m``, default 2 m = ``mpc.protection_radius``);
every rule below that keeps a course passable is stated with it.

Common to every family (:class:`~swarmpc.framework.io.courses.base.CourseParams`)
    *Leader.* It starts at ``(0, 0, altitude_m)`` (default 15 m) and flies straight along +X
    (yaw 90 deg) at ``speed_mps`` (default 8 m/s) and constant altitude for ``duration_s``
    (None: until the formation's tail is ``exit_m`` = 20 m past the course, rounded up to
    the sample grid of ``dt_s`` = 0.5 s). A shorter ``duration_s`` flies the first part of
    the same course: the geometry does not depend on it.

    *Ground.* ``[workspace] z_min_m = 0.0`` in every course (``ceiling_m`` adds ``z_max_m``);
    every obstacle stands on the ground or floats above it.

    *Course extent.* The course runs along the leader's path from ``course_start =
    front + approach_m`` to ``course_start + course_length_m`` (defaults 60 m and 160 m;
    ``front`` is the base shape's front slot ahead of the leader). Since ``approach_m >=
    start_clearance_m + jitter_m`` no structure is within ``start_clearance_m`` of a start.

    *Formation.* N = 1 ... 200 UAVs. The base shape ``shape`` is a lattice of pitch ``s =
    slot_spacing_m`` (default 8 m) of :func:`swarmpc.framework.io.generator.lattice_offsets`:
    ``"ring"`` (default: ring j at radius j s holds up to 6 j slots spread evenly, inner rings
    first; N = 1 is the leader's position), ``"grid"`` or ``"wedge"``; every pair of slots is
    at least s apart. A *column* ``c`` abreast (:func:`~swarmpc.framework.io.generator.
    column_offsets`) has rows of c slots at pitch s across, centred on the leader's track,
    and rows at pitch s along it, centred on the leader; its lateral extent is ``(c - 1) s``.
    A passage of width w holds a formation of lateral extent E when ``E + 2 (R^p +
    clearance_margin_m) <= w`` (default margin 3 m: 5 m from each edge to the outermost UAV).
    The walls' column is ``column_abreast`` wide (default ``min(N, max(2, ceil(sqrt(N) /
    2)))``: 2 for N <= 16, 8 for N = 200).

    *Schedule.* ``[[formation]]`` is the base shape except over the windows a family
    declares (leader x from x_in to x_out): there the column is flown from
    ``(x_in - (R^p + clearance_margin_m) - front_of_column) / v - T`` to ``(x_out + (R^p +
    clearance_margin_m) + back_of_column) / v`` (rounded outwards to the sample grid), where
    ``T = reconfigure_s + d / reconfigure_speed_mps`` (defaults 2 s, 3 m/s) and d is the
    largest slot displacement of the change. Two windows closer than two changes are merged;
    a window that would start before t = 0 starts the mission in the column. At each change
    the UAVs are assigned to the new slots minimising the summed squared displacement
    (``scipy.optimize.linear_sum_assignment``).

    *UAVs.* UAV i starts at its first-phase slot plus a seeded jitter (horizontal disc and
    vertical range of ``jitter_m``, default 0.5 m) at the leader's speed and yaw;
    ``slot_spacing_m - 2 jitter_m - 0.002 >= 2 R^p + separation_margin_m`` (default 1 m)
    keeps every start pair at least 5 m apart, and ``altitude_m - jitter_m > R^p`` keeps
    every envelope above the ground.

    *Placed obstacles* (trees, movers) keep the corridor rule (signed distance >=
    ``leader_clearance_m`` = 5 m from the leader's path over the whole course, whatever
    ``duration_s`` flies of it; a moving obstacle in its own frame, i.e. from the leader
    where it is at each time) and the start rule (>=
    ``start_clearance_m`` = 5 m from every start position and first slot), checked with the
    obstacle's own signed distance on points 0.25 m apart
    (:class:`swarmpc.framework.io.generator.Corridor`); a course whose obstacles cannot be
    placed in 2000 draws each is refused with a message.

``forest`` (:class:`~swarmpc.framework.io.courses.placed.ForestParams`)
    ``n_trees`` vertical cylinders (kind ``cylinder``; default 45 per 160 m of forest) with
    centres uniform in the band ``course_start <= x <= course_end``, ``|y| <=`` widest slot
    + ``forest_margin_m`` (40 m); radius log-uniform in ``tree_radius_m`` (1.5-10 m), height
    uniform in ``tree_height_m`` (20-40 m, above the flight level) or ``inf``
    (``infinite_trees``). Rules: corridor and start rules, and the *gap rule*: the
    footprints of any two trees are at least ``tree_gap_m`` (6 m) > 2 R^p apart. Passable:
    the trunks grown by R^p stay disjoint, so the space a UAV's centre may occupy around them
    is connected (the complement of disjoint discs), and a single UAV passes between any two
    trees; the leader's path itself keeps 5 m from every trunk.

``walls`` (:class:`~swarmpc.framework.io.courses.structures.WallParams`)
    ``n_walls`` (1-3, seeded) walls (kind ``wall``: centre line ``(x0_m, y0_m) -> (x1_m,
    y1_m)``, ``thickness_m`` 1 m, ``z_min_m`` 0, ``z_max_m`` = ``wall_height_m`` 30 m,
    ``openings``) across the path: the first at ``course_start + thickness / 2 + U(0,
    min(spacing_low, length) / 2)``, then at seeded spacings ``wall_spacing_m`` (30-60 m)
    while inside the course. Each spans ``|y| <= max(widest slot, h + slack) +
    corridor_margin_m`` (20 m). The *main opening* holds the column: with ``h = (c - 1) s / 2
    + R^p + clearance_margin_m + opening_slack_m`` (slack 2 m) it spans ``y_c +- h`` with a
    seeded centre ``|y_c| <= slack`` (so it always contains the column's band ``|y| <= (c -
    1) s / 2 + R^p + clearance_margin_m``) and ``z`` in ``altitude +- (R^p +
    clearance_margin_m + slack)`` (8-22 m by default), rounded outwards to the centimetre;
    the wall stands at least 2 m above it. ``extra_openings`` (0-2) further openings of
    seeded width and height in ``[2 (R^p + margin), 2 h]``, at least 2 m of wall from the
    others and from the wall's ends (a wall holds at most 4 openings). The schedule flies
    the column from before the first wall until its tail is past the last one (unless the
    base shape already fits the main opening), and the base shape before and after.
    Passable: every column lane keeps at least R^p + clearance_margin_m from the opening's
    edges, horizontally and vertically.

``urban`` (:class:`~swarmpc.framework.io.courses.structures.UrbanParams`)
    A street grid: the main street of width ``street_width_m`` (default: the walls' column
    extent + 2 (R^p + margin) + 4 m, 22 m for N = 6) centred on the leader's path; along it,
    k blocks separated by cross streets ``side_street_width_m`` (12 m) wide fill the course
    (k: as many blocks of the mean of ``block_length_m`` (30-50 m) as fit, at least one;
    their seeded lengths in that range are scaled to fill it exactly); across it,
    ``block_rows`` (2) rows of blocks on each side of seeded depth ``block_depth_m`` (25-40
    m) separated by streets of the same width. Each block holds one
    building (kind ``box``: centre ``x_m, y_m`` = the block's centre, ``half_width_x_m``,
    ``half_width_y_m``, ``z_min_m`` 0, ``z_max_m`` in ``building_height_m`` (20-60 m),
    ``yaw_deg`` uniform in ``[-building_yaw_deg, building_yaw_deg]`` (30 deg)): its
    half-widths are a seeded share ``building_fill`` (0.5-0.9) of the block's half-extents
    less ``setback_m`` (2 m), scaled down until the yawed footprint's bounding box lies inside
    the block less the setback (the bounding box is the same for either sense of the yaw), and
    rounded down to the centimetre. Passable: every street keeps its full width; when the
    base shape does not fit the main street the schedule flies the widest column that does
    over the city.

``movers`` (:class:`~swarmpc.framework.io.courses.placed.MoverParams`)
    Moving obstacles (``velocity_mps``, constant and known to the UAVs): ``head_on`` spheres
    (radius 12-18 m, 5-7 m/s towards the swarm, centre at the flight level), ``crossing``
    cylinders (radius 8-12 m, 2-4 m/s across the path, height ``crossing_height_m`` = inf)
    and ``overtaking`` spheres (radius 6-10 m, 2-4 m/s along the path: the swarm overtakes
    them), one of each by default. Their encounter points split the course into equal parts
    (seeded order), drawn in the middle half of each. At the encounter time the obstacle is
    placed beside the leader, along the normal to their relative velocity, at the miss
    distance ``radius + leader_clearance_m + 0.5 + U(0, widest slot + miss_spread_m)``: the
    leader's closest approach in the obstacle's frame, so the leader passes clear and the
    outer slots are threatened. Corridor (in the obstacle's frame) and start rules. Written
    with ``[mpc] horizon_short = 6`` (``horizon_short``): a moving obstacle closes in faster
    than a 2 s horizon sees.

``mixed`` (:class:`MixedParams`)
    The course cut into ``sections`` (forest, walls, urban; seeded order) of equal length
    separated by ``section_gap_m`` (30 m), each built by the rules of its family on its part,
    and ``movers`` (1) moving obstacles of seeded types over the whole course by the movers'
    rules (``[mpc] horizon_short = 6`` when there is one).

Randomness
    One :class:`numpy.random.SeedSequence` (``seed``) spawns three generators: jitter, layout
    (sections, walls, buildings, trees in that order), movers. ``[scenario] seed`` is the same
    ``seed``. Limits: ``1 <= N <= 200``, ``0 <= seed < 2**63``. Bad arguments raise
    :class:`~swarmpc.framework.core.errors.ConfigurationError` naming the argument and the allowed
    range; the CLI prints it as one line under the option's name and exits with code 2.

Examples
--------
>>> from swarmpc.framework.io.courses import generate_course_text
>>> text = generate_course_text("forest", 6, seed=1)  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import (
    check_count,
    check_finite,
    check_names,
    set_field,
    unknown,
)
from swarmpc.framework.io.courses.base import (
    HEADING_DEG,
    MAX_COURSE_UAVS,
    Context,
    CourseParams,
    Window,
    assemble,
    schedule,
)
from swarmpc.framework.io.courses.layout import Corridor, leader_table, place_uavs, virtual_leader
from swarmpc.framework.io.courses.placed import (
    MOVER_TYPES,
    ForestParams,
    MoverParams,
    place_movers,
    place_trees,
)
from swarmpc.framework.io.courses.structures import (
    UrbanParams,
    WallParams,
    build_urban,
    build_walls,
)
from swarmpc.framework.io.scenario import dump_scenario, scenario_from_dict, scenario_to_dict

__all__ = [
    "FAMILIES",
    "MAX_COURSE_UAVS",
    "CourseParams",
    "ForestParams",
    "MixedParams",
    "MoverParams",
    "UrbanParams",
    "WallParams",
    "course_table",
    "family_parameters",
    "generate_course",
    "generate_course_text",
]

#: the course families
FAMILIES = ("forest", "walls", "urban", "movers", "mixed")
#: the sections of a mixed course
SECTIONS = ("forest", "walls", "urban")


@dataclasses.dataclass(frozen=True, kw_only=True)
class MixedParams:
    """Parameters of the mixed family (module docstring).

    Parameters
    ----------
    sections
        The families of the sections, default ``("forest", "walls", "urban")`` (flown in a
        seeded order).
    section_gap_m
        Free length (m) between two sections, default 30.
    movers
        Number of moving obstacles, each of a seeded type, default 1.
    """

    sections: tuple[str, ...] = SECTIONS
    section_gap_m: float = 30.0
    movers: int = 1

    def __post_init__(self) -> None:
        set_field(self, "sections", check_names(self, "sections", SECTIONS))
        set_field(self, "section_gap_m", check_finite(self, "section_gap_m", lo=0.0))
        m = self.movers
        if isinstance(m, bool) or not isinstance(m, int) or not 0 <= m <= 20:
            raise ConfigurationError(f"must be an integer in [0, 20], got {m!r}", "movers")


_FAMILY_PARAMS: dict[str, tuple[type, ...]] = {
    "forest": (CourseParams, ForestParams),
    "walls": (CourseParams, WallParams),
    "urban": (CourseParams, UrbanParams),
    "movers": (CourseParams, MoverParams),
    "mixed": (CourseParams, MixedParams, ForestParams, WallParams, UrbanParams, MoverParams),
}
#: parameters of a family's classes that the family does not take
_EXCLUDED = {"mixed": frozenset(MOVER_TYPES)}


def family_parameters(family: str) -> list[str]:
    """The parameter names :func:`generate_course` takes for ``family``."""
    names = []
    for cls in _FAMILY_PARAMS[_family(family)]:
        names += [f.name for f in dataclasses.fields(cls)]
    return [n for n in names if n not in _EXCLUDED.get(family, ())]


def _family(family: Any) -> str:
    if family not in FAMILIES:
        raise ConfigurationError(unknown("course family", FAMILIES, family, named=True), "family")
    return family


def _split(family: str, params: Mapping[str, Any]) -> dict[type, Any]:
    """One parameter object per class of the family (unknown keys refused)."""
    allowed = family_parameters(family)
    for key in params:
        if key not in allowed:
            what = f"parameter of the {family} family"
            raise ConfigurationError(unknown(what, allowed, key, listed=False), str(key))
    out = {}
    for cls in _FAMILY_PARAMS[family]:
        names = {f.name for f in dataclasses.fields(cls)}
        out[cls] = cls(**{k: v for k, v in params.items() if k in names})
    return out


def _sections(
    family: str, ctx: Context, mixed: MixedParams | None, rng: np.random.Generator
) -> list[tuple[str, float, float]]:
    """The course's sections ``(family, x0, x1)`` (m), in flight order."""
    if family == "movers":
        return []
    if family != "mixed":
        return [(family, ctx.course_start, ctx.course_end)]
    assert mixed is not None
    k = len(mixed.sections)
    length = (ctx.p.course_length_m - (k - 1) * mixed.section_gap_m) / k
    if length <= 0:
        raise ConfigurationError(
            f"the {k} sections and their gaps ({mixed.section_gap_m:g} m) do not fit "
            f"course_length_m = {ctx.p.course_length_m:g} m",
            "section_gap_m",
        )
    order = [mixed.sections[i] for i in rng.permutation(k)]
    step = length + mixed.section_gap_m
    return [
        (name, ctx.course_start + i * step, ctx.course_start + i * step + length)
        for i, name in enumerate(order)
    ]


def _movers(family: str, groups: dict[type, Any], rng: np.random.Generator) -> MoverParams | None:
    """The movers' parameters (mixed: ``movers`` of seeded types), or None without movers."""
    if family == "movers":
        return groups[MoverParams]
    if family != "mixed":
        return None
    kinds = [
        MOVER_TYPES[int(rng.integers(len(MOVER_TYPES)))] for _ in range(groups[MixedParams].movers)
    ]
    if not kinds:
        return None
    counts = {k: kinds.count(k) for k in MOVER_TYPES}
    return dataclasses.replace(groups[MoverParams], **counts)


def _build(family: Any, n_uav: Any, seed: Any, params: Mapping[str, Any]) -> dict[str, Any]:
    family = _family(family)
    n = check_count(n_uav, "n_uav", 1, MAX_COURSE_UAVS)
    s = check_count(seed, "seed", 0, 2**63 - 1, "2**63 - 1")
    groups = _split(family, params)
    p: CourseParams = groups[CourseParams]
    ctx = Context.build(n, p)
    for cls in (ForestParams, WallParams, UrbanParams):
        if cls in groups:
            groups[cls].check(ctx)
    rng_jitter, rng_layout, rng_movers = (
        np.random.default_rng(q) for q in np.random.SeedSequence(s).spawn(3)
    )
    sections = _sections(family, ctx, groups.get(MixedParams), rng_layout)
    built: dict[int, list[dict[str, Any]]] = {}
    numbered = dict.fromkeys(SECTIONS, 1)  # the first number of the next section's names
    windows: list[Window] = []
    for i, (name, x0, x1) in enumerate(sections):
        if name in ("walls", "urban"):
            build = build_walls if name == "walls" else build_urban
            params_ = groups[WallParams if name == "walls" else UrbanParams]
            built[i], win = build(ctx, params_, x0, x1, rng_layout, numbered[name])
            numbered[name] += len(built[i])
            windows += win
    duration, phases = schedule(ctx, windows, p.duration_s)
    leader_tab = leader_table(p.speed_mps, HEADING_DEG, p.altitude_m, [(0.0, duration, 0.0)])
    uavs, start_points = place_uavs(
        virtual_leader(leader_tab, p.dt_s).initial,
        phases[0][3],
        p.jitter_m,
        p.speed_mps,
        HEADING_DEG,
        rng_jitter,
    )
    # the corridor rule holds on the whole course, whatever part of it is flown
    whole = max(duration, schedule(ctx, windows, None)[0])
    path = virtual_leader(
        leader_table(p.speed_mps, HEADING_DEG, p.altitude_m, [(0.0, whole, 0.0)]), p.dt_s
    )
    corridor = Corridor(
        path, round(whole / p.dt_s), start_points, p.leader_clearance_m, p.start_clearance_m
    )
    for i, (name, x0, x1) in enumerate(sections):
        if name == "forest":
            fp = groups[ForestParams]
            built[i] = place_trees(ctx, fp, corridor, x0, x1, rng_layout, numbered[name])
            numbered[name] += len(built[i])
    obstacles = [o for i in range(len(sections)) for o in built[i]]
    mp = _movers(family, groups, rng_movers)
    if mp is not None:
        obstacles += place_movers(ctx, mp, corridor, ctx.course_start, ctx.course_end, rng_movers)
    shapes = " / ".join(dict.fromkeys(ph[2] for ph in phases))
    return assemble(
        name=f"{family}-n{n}-s{s}",
        description=(
            f"{family} course: {n} UAVs ({shapes}), {len(obstacles)} obstacles, seed {s} "
            "(swarmpc.framework.courses)"
        ),
        seed=s,
        ctx=ctx,
        leader=leader_tab,
        duration_s=duration,
        phases=phases,
        uavs=uavs,
        obstacles=obstacles,
        mpc=mp.mpc() if mp is not None else None,
    )


def course_table(family: str, n_uav: int, seed: int = 0, **params: Any) -> dict[str, Any]:
    """The table a course is built as, before it is loaded (see the module docstring).

    Parameters
    ----------
    family
        One of :data:`FAMILIES`.
    n_uav
        Number of UAVs N, ``1 <= N <= 200``.
    seed
        Generator seed, ``0 <= seed < 2**63``; also the scenario's run seed.
    **params
        Any of :func:`family_parameters` (each has a documented default).

    Returns
    -------
    dict
        The TOML-shaped table with only what the course sets: ``scenario``, ``leader``,
        ``uavs``, ``formation``, ``obstacles`` (the keys of each kind), ``workspace`` and,
        when a setting is not the default, ``mpc``.

    Raises
    ------
    ConfigurationError
        A bad argument (the path names it: ``family``, ``n_uav``, ``seed`` or the parameter),
        or obstacles that cannot be placed under the rules.
    """
    return _build(family, n_uav, seed, params)


def _scenario(family: str, n_uav: int, seed: int, params: Mapping[str, Any]) -> Any:
    return scenario_from_dict(_build(family, n_uav, seed, params), f"{family} course")


def generate_course(family: str, n_uav: int, seed: int = 0, **params: Any) -> dict[str, Any]:
    """The table of a generated course, validated by the scenario loader.

    The arguments are those of :func:`course_table`; the result is ``scenario_to_dict`` of the
    loaded course (every section written out, the default model, MPC settings and solver
    included), which ``scenario_from_dict`` accepts.

    Raises
    ------
    ConfigurationError
        As :func:`course_table`, or the loader's error (e.g. an obstacle kind that no plugin
        registers).
    """
    return scenario_to_dict(_scenario(family, n_uav, seed, params))


def generate_course_text(family: str, n_uav: int, seed: int = 0, **params: Any) -> str:
    """TOML text of :func:`generate_course` (identical for identical arguments): a comment
    header naming the command that reproduces it, then ``dump_scenario`` of the course."""
    scenario = _scenario(family, n_uav, seed, params)
    header = [
        f"# Generated by `swarmpc scenario generate --family {family} --uavs {n_uav} "
        f"--seed {seed}`",
        "# (swarmpc.framework.courses: the rules of every family are in its module docstring).",
    ]
    if params:
        extra = ", ".join(f"{k}={params[k]!r}" for k in sorted(params))
        header.append(f"# Non-default course parameters: {extra}")
    return "\n".join(header) + "\n" + dump_scenario(scenario)

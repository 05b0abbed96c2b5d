"""Obstacles placed by rejection sampling: the forest's trees and the moving obstacles.

Both are checked against the leader's path and the start points with
:class:`swarmpc.framework.io.generator.Corridor` (the corridor and start rules; a moving obstacle
in its own frame, i.e. against the leader where it is at each time); the trees also keep the
gap rule between footprints. The rules are in the docstring of :mod:`swarmpc.framework.io.courses`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_finite, check_pair, set_field
from swarmpc.framework.io.courses.base import SIZE_DECIMALS, Context
from swarmpc.framework.io.courses.layout import MAX_PLACEMENT_ATTEMPTS, Corridor, place_by_rejection

__all__ = ["ForestParams", "MoverParams", "MOVER_TYPES", "place_movers", "place_trees"]

#: trees per metre of forest when ``n_trees`` is None (45 over the default 160 m course)
TREES_PER_M = 45 / 160
#: the three encounter types of the movers family
MOVER_TYPES = ("head_on", "crossing", "overtaking")
#: largest count of one mover type
MAX_MOVERS = 20


def _int_in(obj: Any, name: str, lo: int, hi: int, allow_none: bool = False) -> int | None:
    v = getattr(obj, name)
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        none = "None or " if allow_none else ""
        raise ConfigurationError(f"must be {none}an integer in [{lo}, {hi}], got {v!r}", name)
    return v


# --------------------------------------------------------------------------- forest


@dataclasses.dataclass(frozen=True, kw_only=True)
class ForestParams:
    """Parameters of the forest (package docstring).

    Parameters
    ----------
    n_trees
        Number of trees; None (default): ``round(45 * L / 160 m)`` for a forest L long (45 on
        the default course).
    tree_radius_m
        (low, high) radius range (m), log-uniform, default (1.5, 10).
    tree_height_m
        (low, high) height range (m), uniform, default (20, 40).
    infinite_trees
        Trees of unlimited height (``height_m = inf``) instead, default False.
    tree_gap_m
        Smallest gap (m) between two trunks' footprints, > 2 R^p, default 6.
    forest_margin_m
        Half-width (m) of the forest band beyond the widest slot, default 40.
    """

    n_trees: int | None = None
    tree_radius_m: tuple[float, float] = (1.5, 10.0)
    tree_height_m: tuple[float, float] = (20.0, 40.0)
    infinite_trees: bool = False
    tree_gap_m: float = 6.0
    forest_margin_m: float = 40.0

    def __post_init__(self) -> None:
        _int_in(self, "n_trees", 0, 2000, allow_none=True)
        for name in ("tree_radius_m", "tree_height_m"):
            set_field(self, name, check_pair(self, name, 0.0, math.inf, strict_lo=True))
        if not isinstance(self.infinite_trees, bool):
            raise ConfigurationError(
                f"must be true or false, got {self.infinite_trees!r}", "infinite_trees"
            )
        set_field(self, "tree_gap_m", check_finite(self, "tree_gap_m", lo=0.0, strict=True))
        set_field(self, "forest_margin_m", check_finite(self, "forest_margin_m", lo=0.0))

    def check(self, ctx: Context) -> None:
        """Rules that need R^p: the gap lets a UAV through between any two trees."""
        need = 2 * ctx.p.protection_radius_m
        if self.tree_gap_m <= need:
            raise ConfigurationError(
                f"must exceed 2 R^p = {need:g} m (a UAV passes between any two trees), got "
                f"{self.tree_gap_m:g}",
                "tree_gap_m",
            )


def place_trees(
    ctx: Context,
    fp: ForestParams,
    corridor: Corridor,
    x0: float,
    x1: float,
    rng: np.random.Generator,
    first: int = 1,
) -> list[dict[str, Any]]:
    """Trees (kind ``"cylinder"``) with centres in ``[x0, x1]`` (m) along the path.

    Every tree keeps the corridor and start rules of ``corridor`` and the gap rule
    (``tree_gap_m``) to the trees placed before it; ``first`` numbers the names.

    Raises
    ------
    ConfigurationError
        Path ``n_trees``: a tree could not be placed in ``MAX_PLACEMENT_ATTEMPTS`` draws.
    """
    count = fp.n_trees if fp.n_trees is not None else round(TREES_PER_M * (x1 - x0))
    band = ctx.half_width + fp.forest_margin_m
    lo, hi = (math.log(r) for r in fp.tree_radius_m)

    def drawer(j: int) -> Callable[[], dict[str, Any]]:
        def draw() -> dict[str, Any]:
            radius = round(math.exp(float(rng.uniform(lo, hi))), SIZE_DECIMALS)
            height = float(rng.uniform(*fp.tree_height_m))
            x = round(float(rng.uniform(x0, x1)), SIZE_DECIMALS) + 0.0
            y = round(float(rng.uniform(-band, band)), SIZE_DECIMALS) + 0.0
            return {
                "kind": "cylinder",
                "name": f"tree {first + j}",
                "x_m": x,
                "y_m": y,
                "radius_m": radius,
                "height_m": math.inf if fp.infinite_trees else round(height, SIZE_DECIMALS),
            }

        return draw

    def refuse(j: int) -> ConfigurationError:
        return ConfigurationError(
            f"could not place tree {j + 1} of {count} by the corridor, start and gap rules in "
            f"{MAX_PLACEMENT_ATTEMPTS} draws: the forest is too dense; use fewer trees, a "
            "smaller tree_gap_m or tree_radius_m, or a wider forest_margin_m",
            "n_trees",
        )

    return place_by_rejection(count, drawer, corridor.with_gap(fp.tree_gap_m), refuse)


# --------------------------------------------------------------------------- movers


@dataclasses.dataclass(frozen=True, kw_only=True)
class MoverParams:
    """Parameters of the moving obstacles (package docstring).

    Parameters
    ----------
    head_on, crossing, overtaking
        Number of obstacles of each encounter type, default 1 each.
    head_on_radius_m, head_on_speed_mps
        Sphere coming head-on: radius (m, default (12, 18)) and speed (m/s, default (5, 7)).
    crossing_radius_m, crossing_speed_mps, crossing_height_m
        Cylinder drifting across the path: radius (m, default (8, 12)), speed (m/s, default
        (2, 4)) and height (m, default inf: a thunderstorm cell).
    overtaking_radius_m, overtaking_speed_mps
        Sphere moving along the path: radius (m, default (6, 10)) and speed (m/s, default
        (2, 4): the swarm overtakes it; faster than the leader, it overtakes the swarm).
    miss_spread_m
        The leader's miss distance beyond ``radius + leader_clearance_m + 0.5`` is drawn
        uniformly in ``[0, half-width of the formation + miss_spread_m]`` (m), default 0.
    horizon_short
        ``[mpc] horizon_short`` written with moving obstacles (they close in faster than a
        2 s horizon sees), default 6; None keeps the MPC default.
    """

    head_on: int = 1
    crossing: int = 1
    overtaking: int = 1
    head_on_radius_m: tuple[float, float] = (12.0, 18.0)
    head_on_speed_mps: tuple[float, float] = (5.0, 7.0)
    crossing_radius_m: tuple[float, float] = (8.0, 12.0)
    crossing_speed_mps: tuple[float, float] = (2.0, 4.0)
    crossing_height_m: float = math.inf
    overtaking_radius_m: tuple[float, float] = (6.0, 10.0)
    overtaking_speed_mps: tuple[float, float] = (2.0, 4.0)
    miss_spread_m: float = 0.0
    horizon_short: int | None = 6

    def __post_init__(self) -> None:
        for name in MOVER_TYPES:
            _int_in(self, name, 0, MAX_MOVERS)
        for kind in MOVER_TYPES:
            for what in ("radius_m", "speed_mps"):
                name = f"{kind}_{what}"
                set_field(self, name, check_pair(self, name, 0.0, math.inf, strict_lo=True))
        h = self.crossing_height_m
        if isinstance(h, bool) or not isinstance(h, int | float) or not h > 0:
            raise ConfigurationError(f"must be > 0 (inf allowed), got {h!r}", "crossing_height_m")
        set_field(self, "crossing_height_m", float(h))
        set_field(self, "miss_spread_m", check_finite(self, "miss_spread_m", lo=0.0))
        _int_in(self, "horizon_short", 2, 1000, allow_none=True)

    def mpc(self) -> dict[str, Any]:
        """The ``[mpc]`` settings written with moving obstacles."""
        return {} if self.horizon_short is None else {"horizon_short": self.horizon_short}


def _velocity(kind: str, speed: float, rng: np.random.Generator) -> np.ndarray:
    if kind == "head_on":
        return np.array([-speed, 0.0, 0.0])
    if kind == "overtaking":
        return np.array([speed, 0.0, 0.0])
    return np.array([0.0, speed if rng.uniform() < 0.5 else -speed, 0.0])


def _mover(
    ctx: Context,
    mp: MoverParams,
    kind: str,
    x_enc: float,
    name: str,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """One candidate: radius, speed, side and miss distance drawn, then placed so that at the
    encounter time the leader passes it at that miss distance (the closest approach in the
    obstacle's frame)."""
    p = ctx.p
    radius = round(float(rng.uniform(*getattr(mp, f"{kind}_radius_m"))), SIZE_DECIMALS)
    speed = round(float(rng.uniform(*getattr(mp, f"{kind}_speed_mps"))), SIZE_DECIMALS)
    u = _velocity(kind, speed, rng)
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    miss = radius + p.leader_clearance_m + 0.5 + rng.uniform(0.0, ctx.half_width + mp.miss_spread_m)
    t_enc = x_enc / p.speed_mps
    rel = u[:2] - np.array([p.speed_mps, 0.0])  # obstacle velocity relative to the leader
    normal = np.array([-rel[1], rel[0]]) / math.hypot(*rel)
    centre = np.array([x_enc, 0.0]) + side * miss * normal - u[:2] * t_enc  # at t = 0
    table: dict[str, Any] = {
        "kind": "cylinder" if kind == "crossing" else "sphere",
        "name": name,
        "x_m": round(float(centre[0]), SIZE_DECIMALS) + 0.0,
        "y_m": round(float(centre[1]), SIZE_DECIMALS) + 0.0,
    }
    if kind == "crossing":
        table.update({"radius_m": radius, "height_m": mp.crossing_height_m})
    else:
        table.update({"z_m": p.altitude_m, "radius_m": radius})
    table["velocity_mps"] = [float(v) + 0.0 for v in u]
    return table


_MOVER_LABELS = {
    "head_on": "head-on sphere",
    "crossing": "crossing cell",
    "overtaking": "overtaking sphere",
}


def place_movers(
    ctx: Context,
    mp: MoverParams,
    corridor: Corridor,
    x0: float,
    x1: float,
    rng: np.random.Generator,
) -> list[dict[str, Any]]:
    """Moving obstacles meeting the leader between x0 and x1 (m).

    The encounter points split ``[x0, x1]`` into equal parts, one per mover, in a seeded
    order of the movers; each mover keeps the corridor and start rules of ``corridor``.

    Raises
    ------
    ConfigurationError
        Path ``movers``: a mover could not be placed in ``MAX_PLACEMENT_ATTEMPTS`` draws.
    """
    kinds = [k for k in MOVER_TYPES for _ in range(getattr(mp, k))]
    order = [kinds[i] for i in rng.permutation(len(kinds))]
    width = (x1 - x0) / max(1, len(order))
    numbers = {k: 0 for k in MOVER_TYPES}
    names = []
    for kind in order:
        numbers[kind] += 1
        names.append(f"{_MOVER_LABELS[kind]} {numbers[kind]}")

    def drawer(j: int) -> Callable[[], dict[str, Any]]:
        def draw() -> dict[str, Any]:
            x_enc = x0 + width * (j + float(rng.uniform(0.25, 0.75)))
            return _mover(ctx, mp, order[j], x_enc, names[j], rng)

        return draw

    def refuse(j: int) -> ConfigurationError:
        return ConfigurationError(
            f"could not place {names[j]} by the corridor and start rules in "
            f"{MAX_PLACEMENT_ATTEMPTS} draws: use a longer course or smaller radii",
            "movers",
        )

    return place_by_rejection(len(order), drawer, corridor.with_gap(None), refuse)

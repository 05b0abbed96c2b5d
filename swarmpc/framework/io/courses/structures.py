"""Structures built by construction: walls with openings and a city of yawed buildings.

Their passages are sized from the formation (package docstring of
:mod:`swarmpc.framework.io.courses`): a wall's main opening holds the column the schedule flies
through it, the main street holds the formation or the column it narrows to. Each builder
returns the obstacle tables and the windows over which the formation must be a column.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_finite, check_pair, set_field
from swarmpc.framework.io.courses.base import SIZE_DECIMALS, Context, Window
from swarmpc.obstacles.wall import MAX_OPENINGS

__all__ = ["UrbanParams", "WallParams", "build_urban", "build_walls"]

#: smallest length (m) of wall between two openings and between an opening and a wall end
MIN_PIER_M = 2.0
#: tries to place one extra opening before it is left out
EXTRA_OPENING_TRIES = 50
#: tolerance (m) kept inside a block for the rounding of a building to the centimetre
ROUNDING_TOL_M = 0.01


def _floor_cm(v: float) -> float:
    return math.floor(v * 10**SIZE_DECIMALS + 1e-9) / 10**SIZE_DECIMALS + 0.0


def _ceil_cm(v: float) -> float:
    return math.ceil(v * 10**SIZE_DECIMALS - 1e-9) / 10**SIZE_DECIMALS + 0.0


def _cm(v: float) -> float:
    return round(float(v), SIZE_DECIMALS) + 0.0


def _int_pair(obj: Any, name: str, lo: int, hi: int) -> tuple[int, int]:
    v = getattr(obj, name)
    try:
        a, b = v
        ok = all(isinstance(x, int) and not isinstance(x, bool) for x in (a, b))
    except (TypeError, ValueError):
        ok = False
    if not ok or not lo <= a <= b <= hi:
        raise ConfigurationError(
            f"must be a pair of integers (low, high), {lo} <= low <= high <= {hi}, got {v!r}",
            name,
        )
    return (a, b)


# --------------------------------------------------------------------------- walls


@dataclasses.dataclass(frozen=True, kw_only=True)
class WallParams:
    """Parameters of the walls (package docstring).

    Parameters
    ----------
    n_walls
        (low, high) number of walls, default (1, 3).
    wall_spacing_m
        (low, high) distance (m) between consecutive walls, default (30, 60).
    wall_thickness_m, wall_height_m
        Thickness (m, default 1) and top (m, default 30) of every wall (its foot on z = 0).
    opening_slack_m
        Slack (m) of the main opening on each side of the column's band, and the range of the
        seeded offset of its centre, default 2.
    extra_openings
        (low, high) number of further openings per wall, default (0, 2); a wall holds at
        most ``MAX_OPENINGS`` (4) openings, the main one included.
    """

    n_walls: tuple[int, int] = (1, 3)
    wall_spacing_m: tuple[float, float] = (30.0, 60.0)
    wall_thickness_m: float = 1.0
    wall_height_m: float = 30.0
    opening_slack_m: float = 2.0
    extra_openings: tuple[int, int] = (0, 2)

    def __post_init__(self) -> None:
        set_field(self, "n_walls", _int_pair(self, "n_walls", 1, 20))
        extra = _int_pair(self, "extra_openings", 0, MAX_OPENINGS - 1)  # one is the main one
        set_field(self, "extra_openings", extra)
        set_field(self, "wall_spacing_m", check_pair(self, "wall_spacing_m", 0.0, math.inf, True))
        for name in ("wall_thickness_m", "wall_height_m"):
            set_field(self, name, check_finite(self, name, lo=0.0, strict=True))
        set_field(self, "opening_slack_m", check_finite(self, "opening_slack_m", lo=0.0))

    def check(self, ctx: Context) -> None:
        """The wall must stand above its openings (every opening is a window in it)."""
        top = _opening_z(ctx, self)[1]
        if self.wall_height_m < top + MIN_PIER_M:
            raise ConfigurationError(
                f"must be >= {top + MIN_PIER_M:g} m (the main opening reaches {top:g} m: "
                f"altitude + R^p + clearance_margin_m + opening_slack_m, and {MIN_PIER_M:g} m "
                f"of wall above it), got {self.wall_height_m:g}",
                "wall_height_m",
            )


def _opening_z(ctx: Context, wp: WallParams) -> tuple[float, float]:
    """Vertical extent (m) of every main opening: the flight level +- (clearance + slack)."""
    half = ctx.p.clearance_m + wp.opening_slack_m
    return _floor_cm(max(0.0, ctx.p.altitude_m - half)), _ceil_cm(ctx.p.altitude_m + half)


def _extra_opening(
    rng: np.random.Generator,
    length: float,
    size: tuple[float, float],
    wall_top: float,
    taken: list[tuple[float, float]],
) -> dict[str, float] | None:
    """A further opening (width and height uniform in ``size``, m) inside the wall and clear
    of the ``taken`` ones by MIN_PIER_M, or None after EXTRA_OPENING_TRIES draws."""
    for _ in range(EXTRA_OPENING_TRIES):
        width, height = (float(rng.uniform(*size)) for _ in range(2))
        start = _cm(rng.uniform(MIN_PIER_M, length - MIN_PIER_M - width))
        end = _cm(start + width)
        bottom = _cm(rng.uniform(0.0, max(0.0, wall_top - MIN_PIER_M - height)))
        top = _cm(bottom + height)
        inside = MIN_PIER_M <= start and end <= length - MIN_PIER_M
        inside = inside and top <= wall_top - MIN_PIER_M
        if inside and all(end + MIN_PIER_M <= a or start >= b + MIN_PIER_M for a, b in taken):
            return {"start_m": start, "end_m": end, "z_min_m": bottom, "z_max_m": top}
    return None


def build_walls(
    ctx: Context, wp: WallParams, x0: float, x1: float, rng: np.random.Generator, first: int = 1
) -> tuple[list[dict[str, Any]], list[Window]]:
    """Walls across the leader's path between x0 and x1 (m), and the column window.

    Returns
    -------
    tuple
        The ``wall`` tables (named from ``wall {first}``) and the windows (empty when the
        base shape fits the main openings).
    """
    p = ctx.p
    abreast = ctx.default_abreast
    need = ctx.column_width(abreast) / 2 + p.clearance_m  # half-width of the column's band
    half_open = need + wp.opening_slack_m
    half_len = max(ctx.half_width, half_open + wp.opening_slack_m) + p.corridor_margin_m
    length = 2 * half_len
    z_lo, z_hi = _opening_z(ctx, wp)
    count = int(rng.integers(wp.n_walls[0], wp.n_walls[1] + 1))
    t = wp.wall_thickness_m
    xs = [x0 + t / 2 + float(rng.uniform(0.0, min(wp.wall_spacing_m[0], x1 - x0) / 2))]
    while len(xs) < count:
        x = xs[-1] + float(rng.uniform(*wp.wall_spacing_m))
        if x + t / 2 > x1:
            break
        xs.append(x)
    walls = []
    for i, xw in enumerate(xs):
        xw = _cm(xw)
        centre = half_len + float(rng.uniform(-wp.opening_slack_m, wp.opening_slack_m))
        main = {
            "start_m": _floor_cm(centre - half_open),
            "end_m": _ceil_cm(centre + half_open),
            "z_min_m": z_lo,
            "z_max_m": z_hi,
        }
        openings = [main]
        n_extra = int(rng.integers(wp.extra_openings[0], wp.extra_openings[1] + 1))
        for _ in range(n_extra):
            taken = [(o["start_m"], o["end_m"]) for o in openings]
            size = (2 * p.clearance_m, 2 * half_open)
            extra = _extra_opening(rng, length, size, wp.wall_height_m, taken)
            if extra is not None:
                openings.append(extra)
        walls.append(
            {
                "kind": "wall",
                "name": f"wall {first + i}",
                "x0_m": xw,
                "y0_m": _cm(-half_len),
                "x1_m": xw,
                "y1_m": _cm(half_len),
                "thickness_m": t,
                "z_min_m": 0.0,
                "z_max_m": wp.wall_height_m,
                "openings": sorted(openings, key=lambda o: o["start_m"]),
            }
        )
    windows: list[Window] = []
    if ctx.fitting_abreast(2 * need) is not None:
        windows.append((xs[0] - t / 2, xs[-1] + t / 2, abreast))
    return walls, windows


# --------------------------------------------------------------------------- urban


@dataclasses.dataclass(frozen=True, kw_only=True)
class UrbanParams:
    """Parameters of the city (package docstring).

    Parameters
    ----------
    street_width_m
        Width (m) of the main street the leader flies along; None (default): the width of
        the walls' default column plus ``2 (R^p + clearance_margin_m) + 4`` m.
    side_street_width_m
        Width (m) of the cross streets and of the streets between block rows, default 12.
    block_length_m, block_depth_m
        (low, high) block length along the path and depth across it (m), defaults (30, 50)
        and (25, 40).
    block_rows
        Rows of blocks on each side of the main street, default 2.
    setback_m
        Smallest distance (m) from a building to its block's edge, default 2.
    building_fill
        (low, high) share of the block's half-extents a building's half-widths take before
        it is scaled to fit its block, default (0.5, 0.9).
    building_yaw_deg
        Buildings are yawed uniformly in ``[-Y, Y]`` deg, default 30.
    building_height_m
        (low, high) roof height (m), default (20, 60).
    """

    street_width_m: float | None = None
    side_street_width_m: float = 12.0
    block_length_m: tuple[float, float] = (30.0, 50.0)
    block_depth_m: tuple[float, float] = (25.0, 40.0)
    block_rows: int = 2
    setback_m: float = 2.0
    building_fill: tuple[float, float] = (0.5, 0.9)
    building_yaw_deg: float = 30.0
    building_height_m: tuple[float, float] = (20.0, 60.0)

    def __post_init__(self) -> None:
        if self.street_width_m is not None:
            w = check_finite(self, "street_width_m", lo=0.0, strict=True)
            set_field(self, "street_width_m", w)
        for name in ("side_street_width_m", "setback_m"):
            set_field(self, name, check_finite(self, name, lo=0.0, strict=True))
        for name in ("block_length_m", "block_depth_m", "building_height_m"):
            set_field(self, name, check_pair(self, name, 0.0, math.inf, strict_lo=True))
        set_field(self, "building_fill", check_pair(self, "building_fill", 0.0, 1.0, True))
        yaw = check_finite(self, "building_yaw_deg", lo=0.0)
        if yaw > 90.0:
            raise ConfigurationError(f"must be in [0, 90] deg, got {yaw!r}", "building_yaw_deg")
        set_field(self, "building_yaw_deg", yaw)
        r = self.block_rows
        if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= 20:
            raise ConfigurationError(f"must be an integer in [1, 20], got {r!r}", "block_rows")
        if 2 * (self.setback_m + ROUNDING_TOL_M) >= min(
            self.block_length_m[0], self.block_depth_m[0]
        ):
            raise ConfigurationError(
                "2 (setback_m + 0.01) must be smaller than the smallest block length and depth, "
                f"got setback_m={self.setback_m:g}",
                "setback_m",
            )

    def width(self, ctx: Context) -> float:
        """The main street's width (m)."""
        if self.street_width_m is not None:
            return self.street_width_m
        return ctx.column_width(ctx.default_abreast) + 2 * ctx.p.clearance_m + 4.0

    def check(self, ctx: Context) -> None:
        """The main street must let one UAV through with the passage clearance."""
        need = 2 * ctx.p.clearance_m
        if self.width(ctx) < need:
            raise ConfigurationError(
                f"must be >= 2 (R^p + clearance_margin_m) = {need:g} m, got {self.width(ctx):g}",
                "street_width_m",
            )


def _building(
    up: UrbanParams, block: tuple[float, float, float, float], name: str, rng: np.random.Generator
) -> dict[str, Any]:
    """One yawed building whose footprint fits ``block`` = (x0, x1, y0, y1) less the setback."""
    bx0, bx1, by0, by1 = block
    ax = (bx1 - bx0) / 2 - up.setback_m - ROUNDING_TOL_M
    ay = (by1 - by0) / 2 - up.setback_m - ROUNDING_TOL_M
    yaw = round(float(rng.uniform(-up.building_yaw_deg, up.building_yaw_deg)), 2) + 0.0
    hx = float(rng.uniform(*up.building_fill)) * ax
    hy = float(rng.uniform(*up.building_fill)) * ay
    c, s = abs(math.cos(math.radians(yaw))), abs(math.sin(math.radians(yaw)))
    scale = min(1.0, ax / (hx * c + hy * s), ay / (hx * s + hy * c))
    return {
        "kind": "box",
        "name": name,
        "x_m": _cm((bx0 + bx1) / 2),
        "y_m": _cm((by0 + by1) / 2),
        "half_width_x_m": _floor_cm(hx * scale),
        "half_width_y_m": _floor_cm(hy * scale),
        "z_min_m": 0.0,
        "z_max_m": _cm(rng.uniform(*up.building_height_m)),
        "yaw_deg": yaw,
    }


def build_urban(
    ctx: Context, up: UrbanParams, x0: float, x1: float, rng: np.random.Generator, first: int = 1
) -> tuple[list[dict[str, Any]], list[Window]]:
    """Blocks between x0 and x1 (m) on both sides of the main street, one building each.

    Returns
    -------
    tuple
        The ``box`` tables (named from ``building {first}``) and the windows (a column over
        the city when the base shape does not fit the main street).
    """
    width = up.width(ctx)
    street = up.side_street_width_m
    mean = sum(up.block_length_m) / 2
    count = max(1, math.floor((x1 - x0 + street) / (mean + street)))
    lengths = rng.uniform(*up.block_length_m, size=count)
    lengths *= (x1 - x0 - (count - 1) * street) / lengths.sum()  # the blocks fill [x0, x1]
    starts = x0 + np.concatenate([[0.0], np.cumsum(lengths + street)[:-1]])
    spans = [(float(a), float(a + b)) for a, b in zip(starts, lengths, strict=True)]
    if min(lengths) <= 2 * (up.setback_m + ROUNDING_TOL_M):
        raise ConfigurationError(
            f"the city's {x1 - x0:.4g} m hold no block longer than 2 (setback_m + 0.01) m",
            "course_length_m",
        )
    rows: list[tuple[float, float]] = []
    for side in (1.0, -1.0):
        y = width / 2
        for _ in range(up.block_rows):
            depth = float(rng.uniform(*up.block_depth_m))
            a, b = side * y, side * (y + depth)
            rows.append((min(a, b), max(a, b)))
            y += depth + up.side_street_width_m
    buildings = []
    for y0, y1 in rows:
        for bx0, bx1 in spans:
            name = f"building {first + len(buildings)}"
            buildings.append(_building(up, (bx0, bx1, y0, y1), name, rng))
    windows: list[Window] = []
    abreast = ctx.fitting_abreast(width)
    if abreast is not None:
        windows.append((spans[0][0], spans[-1][1], abreast))
    return buildings, windows

"""Shared pieces of the course families: parameters, the formation schedule and the assembly.

The rules are documented in :mod:`swarmpc.framework.io.courses`; this module implements the part
that every family shares: :class:`CourseParams` (swarm, leader, course extent, clearances),
:class:`Context` (what a family builder reads), the formation schedule that narrows the
formation to a column over the passages a family declares (:func:`schedule`), and
:func:`assemble` (the TOML-shaped table with ``[workspace]``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_finite, check_names, set_field
from swarmpc.framework.io.courses.layout import (
    LATTICES,
    assign_slots,
    check_duration,
    check_start_geometry,
    column_offsets,
    formation_phases,
    lattice_offsets,
)

__all__ = [
    "HEADING_DEG",
    "MAX_COURSE_UAVS",
    "SIZE_DECIMALS",
    "Context",
    "CourseParams",
    "Window",
    "assemble",
    "ceil_to",
    "floor_to",
    "schedule",
]

#: largest swarm of a course
MAX_COURSE_UAVS = 200
#: the leader's yaw (deg, from +Y towards +X): it flies along +X
HEADING_DEG = 90.0
#: longest course mission (s)
MAX_DURATION_S = 3600.0
#: decimals (of a metre) of generated obstacle coordinates and sizes
SIZE_DECIMALS = 2
#: R^p of the default MPC settings (m); another value is written as ``[mpc] protection_radius``
DEFAULT_PROTECTION_RADIUS_M = 2.0


def floor_to(value: float, step: float) -> float:
    """``value`` rounded down to a multiple of ``step`` (tolerant to 1e-9 of float noise)."""
    return round(math.floor(value / step + 1e-9) * step, 9) + 0.0


def ceil_to(value: float, step: float) -> float:
    """``value`` rounded up to a multiple of ``step`` (tolerant to 1e-9 of float noise)."""
    return round(math.ceil(value / step - 1e-9) * step, 9) + 0.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class CourseParams:
    """The parameters every family shares (module docstring of the package for the rules).

    Parameters
    ----------
    slot_spacing_m
        Pitch s (m) of every lattice (base shape and column), default 8.
    jitter_m
        Initial-position jitter (m), default 0.5.
    separation_margin_m
        Initial separation beyond 2 R^p (m), default 1.
    shape
        Base formation: ``"ring"`` (default), ``"grid"`` or ``"wedge"``.
    column_abreast
        UAVs abreast in the walls' column; None (default) ``min(N, max(2, ceil(sqrt(N) / 2)))``.
    speed_mps, altitude_m
        Leader speed (m/s, default 8) and altitude (m, default 15).
    duration_s, dt_s
        Mission length (s; None, the default: until the formation's tail is ``exit_m`` past
        the course) and sample period (s, default 0.5).
    approach_m, course_length_m
        The course starts ``approach_m`` (default 60) ahead of the formation's front slot at
        t = 0 and is ``course_length_m`` (default 160) long along the leader's path.
    corridor_margin_m
        Width (m) beyond the widest slot that walls and the city span, default 20.
    leader_clearance_m, start_clearance_m
        Clearance (m, > R^p) of placed obstacles (trees, movers) from the leader's path and
        of every obstacle from the start points, default 5.
    clearance_margin_m
        Margin (m) beyond R^p between a UAV and the edge of a passage (openings, streets),
        default 3.
    reconfigure_s, reconfigure_speed_mps
        A formation change is ordered ``reconfigure_s + d / reconfigure_speed_mps`` before it
        must be complete (d: the largest slot displacement, m), defaults 2 s and 3 m/s.
    exit_m
        Distance (m) the formation's tail flies past the course when ``duration_s`` is None.
    ceiling_m
        ``[workspace] z_max_m`` (m) or None (default: no ceiling).
    protection_radius_m
        R^p (m), default 2 (the MPC default; another value is written to ``[mpc]``).
    """

    slot_spacing_m: float = 8.0
    jitter_m: float = 0.5
    separation_margin_m: float = 1.0
    shape: str = "ring"
    column_abreast: int | None = None
    speed_mps: float = 8.0
    altitude_m: float = 15.0
    duration_s: float | None = None
    dt_s: float = 0.5
    approach_m: float = 60.0
    course_length_m: float = 160.0
    corridor_margin_m: float = 20.0
    leader_clearance_m: float = 5.0
    start_clearance_m: float = 5.0
    clearance_margin_m: float = 3.0
    reconfigure_s: float = 2.0
    reconfigure_speed_mps: float = 3.0
    exit_m: float = 20.0
    ceiling_m: float | None = None
    protection_radius_m: float = DEFAULT_PROTECTION_RADIUS_M

    def __post_init__(self) -> None:
        for name in (
            "slot_spacing_m",
            "speed_mps",
            "altitude_m",
            "dt_s",
            "course_length_m",
            "reconfigure_speed_mps",
            "protection_radius_m",
        ):
            set_field(self, name, check_finite(self, name, lo=0.0, strict=True))
        for name in (
            "jitter_m",
            "separation_margin_m",
            "corridor_margin_m",
            "clearance_margin_m",
            "reconfigure_s",
            "exit_m",
        ):
            set_field(self, name, check_finite(self, name, lo=0.0))
        rp = self.protection_radius_m
        for name in ("leader_clearance_m", "start_clearance_m"):
            set_field(self, name, check_finite(self, name, lo=rp, strict=True, why="R^p"))
        low = self.start_clearance_m + self.jitter_m
        set_field(
            self, "approach_m", check_finite(self, "approach_m", lo=low, why="start_clearance_m")
        )
        set_field(self, "shape", check_names(self, "shape", LATTICES)[0])
        if self.column_abreast is not None:
            c = self.column_abreast
            if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= MAX_COURSE_UAVS:
                raise ConfigurationError(
                    f"must be None or an integer in [1, {MAX_COURSE_UAVS}], got {c!r}",
                    "column_abreast",
                )
        if self.duration_s is not None:
            d = check_finite(self, "duration_s", lo=0.0, strict=True)
            if d > MAX_DURATION_S:
                raise ConfigurationError(
                    f"must be at most {MAX_DURATION_S:g} s, got {d!r}", "duration_s"
                )
            check_duration(self, d)
            set_field(self, "duration_s", d)
        if self.ceiling_m is not None:
            top = self.altitude_m + self.jitter_m + rp
            set_field(
                self,
                "ceiling_m",
                check_finite(self, "ceiling_m", lo=top, strict=True, why="altitude + jitter + R^p"),
            )
        check_start_geometry(self, rp)

    @property
    def clearance_m(self) -> float:
        """R^p + clearance_margin_m (m): the distance kept between a UAV and a passage's edge."""
        return self.protection_radius_m + self.clearance_margin_m


#: ``(x_enter_m, x_exit_m, abreast)``: over the leader's x in [x_enter, x_exit] (m) the swarm
#: must fly as a column ``abreast`` UAVs wide
Window = tuple[float, float, int]


@dataclasses.dataclass(frozen=True)
class Context:
    """What a family builder reads: the swarm size, the parameters and the base slots.

    Attributes
    ----------
    n
        Number of UAVs N.
    p
        The shared parameters.
    base
        Base-shape slots (m), shape (N, 3), leader body frame.
    """

    n: int
    p: CourseParams
    base: np.ndarray

    @classmethod
    def build(cls, n: int, p: CourseParams) -> Context:
        """The context of N UAVs in the base shape of ``p``."""
        return cls(n, p, lattice_offsets(p.shape, n, p.slot_spacing_m))

    @property
    def half_width(self) -> float:
        """Largest lateral offset |x_rd| (m) of the base shape."""
        return float(np.max(np.abs(self.base[:, 0])))

    @property
    def course_start(self) -> float:
        """Leader x (m) where the course begins: ``approach_m`` ahead of the front slot."""
        return float(np.max(self.base[:, 1], initial=0.0)) + self.p.approach_m

    @property
    def course_end(self) -> float:
        """Leader x (m) where the course ends."""
        return self.course_start + self.p.course_length_m

    @property
    def default_abreast(self) -> int:
        """``column_abreast`` or its default ``min(N, max(2, ceil(sqrt(N) / 2)))``."""
        if self.p.column_abreast is not None:
            return min(self.n, self.p.column_abreast)
        return min(self.n, max(2, math.ceil(math.sqrt(self.n) / 2)))

    def column(self, abreast: int) -> np.ndarray:
        """Column slots ``abreast`` wide (m), shape (N, 3)."""
        return column_offsets(self.n, self.p.slot_spacing_m, abreast)

    def column_width(self, abreast: int) -> float:
        """Lateral extent (m) of the column ``abreast`` wide, ``(min(abreast, N) - 1) s``."""
        return (min(abreast, self.n) - 1) * self.p.slot_spacing_m

    def fitting_abreast(self, width: float) -> int | None:
        """None when the base shape fits a passage ``width`` m wide (its lateral extent plus
        ``2 clearance_m``), else the widest column that does (at least 1 abreast)."""
        extent = float(np.ptp(self.base[:, 0]))
        if extent + 2 * self.p.clearance_m <= width:
            return None
        c = math.floor((width - 2 * self.p.clearance_m) / self.p.slot_spacing_m + 1e-9) + 1
        return max(1, min(self.n, c))


def _change_time(p: CourseParams, a: np.ndarray, b: np.ndarray) -> float:
    """Time (s) a change from slots ``a`` to ``b`` is ordered before it must be complete."""
    moved = np.linalg.norm(assign_slots(a, b) - a, axis=1)
    return p.reconfigure_s + float(moved.max(initial=0.0)) / p.reconfigure_speed_mps


def _interval(ctx: Context, x0: float, x1: float, c: int) -> tuple[float, float]:
    """Leader times (s, on the sample grid) between which the column ``c`` wide is flown."""
    p = ctx.p
    col = ctx.column(c)
    front = float(np.max(col[:, 1]))
    back = float(np.max(-col[:, 1]))
    t_in = (x0 - p.clearance_m - front) / p.speed_mps - _change_time(p, ctx.base, col)
    t_out = (x1 + p.clearance_m + back) / p.speed_mps
    return floor_to(t_in, p.dt_s), ceil_to(t_out, p.dt_s)


def _merged(ctx: Context, windows: Sequence[Window]) -> list[tuple[float, float, int]]:
    """Column intervals ``(t_in, t_out, abreast)``: windows closer than two formation changes
    are merged (the narrower column, over both)."""
    spans = sorted([list(w) for w in windows])
    while True:
        out: list[list] = []
        for w in spans:
            if out:
                a, b = _interval(ctx, *out[-1]), _interval(ctx, *w)
                gap = 2 * _change_time(ctx.p, ctx.column(out[-1][2]), ctx.base)
                if b[0] <= a[1] + gap:
                    out[-1] = [out[-1][0], max(out[-1][1], w[1]), min(out[-1][2], w[2])]
                    continue
            out.append(list(w))
        if len(out) == len(spans):
            break
        spans = out
    return [(*_interval(ctx, *w), int(w[2])) for w in spans]


def schedule(
    ctx: Context, windows: Sequence[Window], duration_s: float | None
) -> tuple[float, list[tuple[float, float, str, np.ndarray]]]:
    """The mission length and the formation phases ``(t_start_s, t_end_s, shape, slots)``.

    The base shape is flown except over the column intervals of the ``windows`` (merged, see
    :func:`_merged`); an interval that starts before t = 0 starts the mission in the column.
    ``duration_s`` None: the leader flies until the formation's tail is ``exit_m`` past the
    course end (and past every column interval), rounded up to the sample grid.
    """
    p = ctx.p
    spans = _merged(ctx, windows)
    if duration_s is None:
        slots = [ctx.base] + [ctx.column(c) for *_, c in spans]
        back = max(float(np.max(-s[:, 1], initial=0.0)) for s in slots)
        t_end = (ctx.course_end + back + p.exit_m) / p.speed_mps
        duration_s = ceil_to(max([t_end] + [b for _, b, _ in spans]), p.dt_s)
        if duration_s > MAX_DURATION_S:
            raise ConfigurationError(
                f"the course needs {duration_s:g} s, more than {MAX_DURATION_S:g} s: use a "
                "shorter course_length_m or fewer UAVs",
                "duration_s",
            )
    phases: list[tuple[float, float, str, np.ndarray]] = []
    t = 0.0
    for t_in, t_out, c in spans:
        t_in, t_out = max(t_in, 0.0), min(t_out, duration_s)
        if t_in >= duration_s or t_out <= t_in:
            continue
        if t_in > t:
            phases.append((t, t_in, p.shape, ctx.base))
        phases.append((t_in, t_out, "line" if c >= ctx.n else "column", ctx.column(c)))
        t = t_out
    if t < duration_s:
        phases.append((t, duration_s, p.shape, ctx.base))
    return duration_s, phases


def assemble(
    *,
    name: str,
    description: str,
    seed: int,
    ctx: Context,
    leader: dict[str, Any],
    duration_s: float,
    phases: Sequence[tuple[float, float, str, np.ndarray]],
    uavs: list[dict[str, Any]],
    obstacles: list[dict[str, Any]],
    mpc: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The TOML-shaped table of a course: ``[scenario]``, ``[leader]`` (the ``leader`` table),
    ``[[uavs]]``, ``[[formation]]``, ``[[obstacles]]``, ``[workspace]`` (ground z = 0 and
    the optional ceiling) and ``[mpc]`` when a setting differs from the defaults."""
    p = ctx.p
    workspace: dict[str, float] = {"z_min_m": 0.0}
    if p.ceiling_m is not None:
        workspace["z_max_m"] = p.ceiling_m
    table: dict[str, Any] = {
        "scenario": {
            "name": name,
            "description": description,
            "duration_s": duration_s,
            "dt_s": p.dt_s,
            "seed": seed,
        },
        "leader": leader,
        "uavs": uavs,
        "formation": formation_phases(phases),
        "obstacles": obstacles,
        "workspace": workspace,
    }
    settings = dict(mpc or {})
    if p.protection_radius_m != DEFAULT_PROTECTION_RADIUS_M:
        settings["protection_radius"] = p.protection_radius_m
    if settings:
        table["mpc"] = settings
    return table

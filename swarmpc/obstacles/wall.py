"""Wall obstacle: a vertical slab along a horizontal segment, with rectangular openings.

Geometry
--------
The centre line runs from (x0, y0) to (x1, y1) (m), length ``L``; the wall is ``thickness``
thick (``t = thickness / 2`` on each side of the centre line) and occupies
``z_min <= z <= z_max``. With the unit direction ``u = (x1 - x0, y1 - y0) / L`` and the normal
``n = (-u_y, u_x)``, a point has wall coordinates ``a = (p - p0) . u`` (along, m from (x0, y0))
and ``b = (p - p0) . n`` (across). An opening ``{start_m, end_m, z_min_m, z_max_m}`` removes
``start < a < end``, ``z_min < z < z_max`` through the whole thickness: a window, a door (its
``z_min_m`` on the wall's base) or a notch (reaching the top or an end). The solid is the
wall's face shape ``S`` (the rectangle ``[0, L] x [z_min, z_max]`` minus the openings, in
(a, z)) extruded over ``|b| <= t``.

Signed distance (exact)
-----------------------
:meth:`Wall.sdf` is written over :mod:`swarmpc.framework.core.mathops` in three parts, all exact:

1. Outside ``S`` (in the face plane): the distance to ``S`` is the smallest distance to its
   solid rectangles (the columns between openings, and below / above each opening its sill
   and lintel): the minimum of their squared distances, one square root.
2. Inside ``S``: minus the distance to the complement, i.e. ``max(max(q_a, q_z), -d_open)``
   with ``q`` the outer rectangle's face offsets and ``d_open`` the distance to the nearest
   opening (again one root over the minimum of squared distances).
3. The extrusion: with ``q_b = |b| - t`` and ``s`` the signed distance of part 1 / 2, the
   solid's signed distance is ``sqrt(max(s, 0)^2 + max(q_b, 0)^2) + min(max(s, q_b), 0)``
   (the distance to a product of two sets).

So the wall's sdf is the Euclidean signed distance everywhere (1-Lipschitz, which the
continuous clearance rows of the planner and ``swarmpc verify``'s bounds rely on), to the
``NORM_EPS2`` regularisation of the roots (2e-7 m). Unused opening slots and degenerate pieces
(a column of zero width between two openings that touch, a door's empty sill) are masked.

One parameter row, one geometry
-------------------------------
A wall with openings needs ``8 + 4 K`` parameters for ``K`` openings (the row is documented
at :meth:`Wall.parameter_row`). Rather than expanding a wall into separate box obstacles
(one clearance row each, but then each piece also had its own avoidance terms and the
planner, ``swarmpc verify`` and the figures would each need to know about the expansion),
``Obstacle.PARAM_WIDTH`` is 24: room for :data:`MAX_OPENINGS` = 4 openings, so a wall is ONE
obstacle with one sdf (the clearance rows of every solver), one activation (the opening rule
below), and FCL pieces and drawing pieces that are the same solid rectangles as part 1. A
wall with more openings is refused with the advice to split it into several walls.

Avoidance terms (the opening rule)
----------------------------------
The paper's per-obstacle terms (leap over the top, eq. 15; bypass barrier, eq. 14) would lift
a UAV heading for a window into the wall above it, or push it into the frame. A wall instead
decides in this order, from the state at time k (:meth:`Wall.activation`):

* off when its surface is farther than d^d, when the UAV flies more than R^p above its top
  (``"above"``) or below its base (``"below"``), or when the horizontal velocity ray does not
  cross the centre line's plane ahead within R^p of the wall's ends (``"off"``: a UAV flying
  away from the wall, e.g. just out of a window, or parallel to it);
* ``"opening"`` when the ray crosses the plane inside an opening that **admits** the UAV
  (width and height >= 2 R^p + 2 :data:`OPENING_MARGIN`), at the UAV's altitude or at the
  altitude of its 3-D velocity ray there: no leap term and no bypass barrier; the hard
  clearance rows alone keep the UAV clear of the frame. A z term pulls the UAV to the
  opening's mid-height while its altitude is outside the band the opening admits
  (``z_min + R^p + margin .. z_max - R^p - margin``), weight r^z (Delta h / (0.1 Delta
  lambda_max))^2 of eqs. 13 and 18;
* otherwise the paper's terms for the whole wall (:func:`segment_avoidance`), with eq. 16
  read for a plane segment: leap over ``z_max + R^p`` (eq. 15) when the path over the top,
  ``2 t + 2 sqrt((z_max - z)^2 + d^2)`` (``d`` the distance to the face), is shorter than the
  path around the nearer end, ``pi t + 2 sqrt(d^2 + a_e^2)`` (``a_e`` the distance along the
  wall from the ray's crossing to that end), else bypass: the barrier of eq. 14 around a circle
  on the centre line that covers the wall from the nearer end to R^p beyond the crossing
  (so the radial push of the barrier has a component towards that end), or the whole wall's
  circumscribed circle when that is smaller. ``leap_when_above_footprint`` applies over the
  wall's footprint.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.geometry import NORM_EPS2
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import fabs, fmax, fmin, select, sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import check_keys, display_name, number

#: openings one wall can hold (its parameter row: 8 + 4 * MAX_OPENINGS = PARAM_WIDTH floats)
MAX_OPENINGS = 4
#: margin (m) on each side of a UAV's protection sphere for an opening to admit it: an
#: opening admits a UAV when its width and height are at least 2 R^p + 2 OPENING_MARGIN
OPENING_MARGIN = 0.5
#: squared distance (m^2) of an unused opening slot or a degenerate piece (never the minimum)
_BIG = 1.0e12

#: keys of a ``[[obstacles]]`` table of kind "wall"
KEYS = {
    "kind",
    "name",
    "x0_m",
    "y0_m",
    "x1_m",
    "y1_m",
    "thickness_m",
    "z_min_m",
    "z_max_m",
    "openings",
}
#: keys of one ``openings`` table
OPENING_KEYS = {"start_m", "end_m", "z_min_m", "z_max_m"}


@dataclasses.dataclass(frozen=True)
class Opening:
    """A rectangular opening through a wall: ``start < a < end`` (m along the wall from its
    first end point) and ``z_min < z < z_max`` (m)."""

    start: float
    end: float
    z_min: float
    z_max: float

    @property
    def width(self) -> float:
        """Extent along the wall (m)."""
        return self.end - self.start

    @property
    def height(self) -> float:
        """Vertical extent (m)."""
        return self.z_max - self.z_min

    def admits(self, protection_radius: float, margin: float = OPENING_MARGIN) -> bool:
        """Width and height are at least 2 R^p + 2 margin (m): a UAV's protection sphere
        fits through with ``margin`` to spare on each side."""
        need = 2.0 * protection_radius + 2.0 * margin
        return self.width >= need and self.height >= need

    def to_config(self) -> dict[str, float]:
        """The ``openings`` table of this opening."""
        return {
            "start_m": self.start,
            "end_m": self.end,
            "z_min_m": self.z_min,
            "z_max_m": self.z_max,
        }


# --------------------------------------------------------------------------- envelope


@dataclasses.dataclass(frozen=True)
class SegmentEnvelope:
    """A vertical slab along a horizontal segment: what the avoidance terms of a wall (and of
    a group of obstacles, :mod:`swarmpc.obstacles.groups`) read.

    Attributes
    ----------
    x0, y0
        First end point of the centre line (m).
    ux, uy
        Unit direction of the centre line.
    length
        Length of the centre line (m), > 0.
    half_thickness
        Half the extent across the centre line (m).
    z_min, z_max
        Base and top altitudes (m).
    """

    x0: float
    y0: float
    ux: float
    uy: float
    length: float
    half_thickness: float
    z_min: float
    z_max: float

    def local(self, x: float, y: float) -> tuple[float, float]:
        """Wall coordinates (a, b) (m) of the point (x, y): along and across."""
        dx, dy = x - self.x0, y - self.y0
        return dx * self.ux + dy * self.uy, dy * self.ux - dx * self.uy

    def local_velocity(self, vx: float, vy: float) -> tuple[float, float]:
        """Components (m/s) of a horizontal velocity along and across the centre line."""
        return vx * self.ux + vy * self.uy, vy * self.ux - vx * self.uy

    def point(self, a: float) -> tuple[float, float]:
        """World (x, y) (m) of abscissa ``a`` on the centre line."""
        return self.x0 + a * self.ux, self.y0 + a * self.uy

    def crossing(
        self, x: float, y: float, vx: float, vy: float, ray_only: bool = True
    ) -> float | None:
        """Time (s) at which the horizontal velocity ray (or line) through (x, y) crosses the
        centre line's plane, or None when it does not (parallel, or behind for a ray)."""
        _, b = self.local(x, y)
        _, vb = self.local_velocity(vx, vy)
        if abs(vb) < 1e-9:
            return None
        t = -b / vb
        if ray_only and t < 0.0:
            return None
        return t

    def above_footprint(self, x: float, y: float) -> bool:
        """The point (x, y) lies over the slab's footprint rectangle."""
        a, b = self.local(x, y)
        return 0.0 <= a <= self.length and abs(b) <= self.half_thickness

    def ray_distance(self, x: float, y: float, vx: float, vy: float, ray_only: bool) -> float:
        """Horizontal distance (m) from the velocity ray (or line) to the centre segment."""
        p = np.array([x, y])
        d = np.array([vx, vy])
        s0 = np.array([self.x0, self.y0])
        s1 = np.array(self.point(self.length))
        return _ray_segment_distance(p, d, s0, s1, ray_only)


def _ray_segment_distance(
    p: np.ndarray, d: np.ndarray, s0: np.ndarray, s1: np.ndarray, ray_only: bool
) -> float:
    """Distance (m) between the ray (or line) p + t d and the segment s0-s1 in the plane."""
    e = s1 - s0
    dd = float(d @ d)
    if dd == 0.0:
        return _point_segment_distance(p, s0, s1)
    den = d[0] * e[1] - d[1] * e[0]
    if abs(den) > 1e-12:
        w = s0 - p
        t = (w[0] * e[1] - w[1] * e[0]) / den
        s = (w[0] * d[1] - w[1] * d[0]) / den
        if 0.0 <= s <= 1.0 and (t >= 0.0 or not ray_only):
            return 0.0
    cands = [_point_segment_distance(p, s0, s1)]
    for q in (s0, s1):
        t = float((q - p) @ d) / dd
        if ray_only:
            t = max(t, 0.0)
        cands.append(float(np.linalg.norm(p + t * d - q)))
    return min(cands)


def _point_segment_distance(p: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> float:
    e = s1 - s0
    ee = float(e @ e)
    t = 0.0 if ee == 0.0 else min(max(float((p - s0) @ e) / ee, 0.0), 1.0)
    return float(np.linalg.norm(p - (s0 + t * e)))


def segment_avoidance(
    env: SegmentEnvelope,
    state: np.ndarray,
    a_ref: float,
    settings: Any,
    *,
    ray_distance: float,
    above_footprint: bool | None = None,
) -> Activation:
    """The paper's leap / bypass terms for a whole slab (eqs. 14-16 read for a segment).

    Parameters
    ----------
    env
        The slab.
    state
        UAV kinematic state ``[x, y, v_h, psi, z, v_z]`` (m, m, m/s, rad, m, m/s).
    a_ref
        Abscissa (m along the centre line) where the velocity ray meets the slab; clipped to
        ``[0, length]``.
    settings
        :class:`swarmpc.framework.core.settings.MPCSettings`.
    ray_distance
        Recorded in the activation (m).
    above_footprint
        The UAV is over the slab's footprint (default: computed from ``env``).

    Returns
    -------
    Activation
        ``"leap"``: z term towards ``z_max + R^p`` with eq. 15's weight
        ``r^z ((z_max + R^p) / max(z, z_floor))^2``; ``"bypass"``: xy term ``(c_x, c_y, R)``,
        the circle on the centre line covering the slab from the nearer end to R^p beyond
        ``a_ref`` (radius ``R = sqrt(r^2 + t^2)``, ``r = min(a_e + R^p, L / 2)``), whose
        barrier (eq. 14) pushes the UAV round that end. Eq. 16 chooses: leap when
        ``2 t + 2 sqrt((z_max - z)^2 + d^2) < pi t + 2 sqrt(d^2 + a_e^2)``, or when the UAV is
        already over the footprint and ``leap_when_above_footprint`` is set.
    """
    x, y, z = float(state[0]), float(state[1]), float(state[4])
    rp = float(settings.protection_radius)
    length, ht, top = env.length, env.half_thickness, env.z_max
    a_ref = min(max(float(a_ref), 0.0), length)
    _, b = env.local(x, y)
    d_face = max(abs(b) - ht, 0.0)
    near_start = a_ref <= length - a_ref
    a_e = min(a_ref, length - a_ref)
    d_t = 2.0 * ht + 2.0 * math.hypot(top - z, d_face)  # eq. 16, over the top
    d_a = math.pi * ht + 2.0 * math.hypot(d_face, a_e)  # eq. 16, round the nearer end
    if above_footprint is None:
        above_footprint = env.above_footprint(x, y)
    if (settings.leap_when_above_footprint and above_footprint) or d_t < d_a:
        z_floor = max(z, settings.cylinder_weight_min_altitude)
        weight = settings.r_obs_z * ((top + rp) / z_floor) ** 2  # r_c^z of eq. 15
        return Activation(
            within_detection=True, ray_distance=ray_distance, z_term=(top + rp, weight), mode="leap"
        )
    half = min(a_e + rp, 0.5 * length)
    cx, cy = env.point(half if near_start else length - half)
    return Activation(
        within_detection=True,
        ray_distance=ray_distance,
        xy_term=(cx, cy, math.hypot(half, ht)),
        mode="bypass",
    )


# --------------------------------------------------------------------------- the wall


def _opening(table: Any, path: str, length: float, z_min: float, z_max: float) -> Opening:
    if not isinstance(table, Mapping):
        raise ConfigurationError(
            f"must be a table {{start_m, end_m, z_min_m, z_max_m}}, got {table!r}", path
        )
    check_keys(table, OPENING_KEYS, path)
    start = number(table, "start_m", path)
    if not 0.0 <= start < length:
        raise ConfigurationError(
            f"must be in [0, {length:g}) (m along the wall from (x0_m, y0_m); the wall is "
            f"{length:g} m long), got {start!r}",
            f"{path}.start_m",
        )
    end = number(table, "end_m", path)
    if not start < end <= length:
        raise ConfigurationError(
            f"must be in (start_m = {start:g}, {length:g}] (m along the wall; the wall is "
            f"{length:g} m long), got {end!r}",
            f"{path}.end_m",
        )
    lo = number(table, "z_min_m", path, default=z_min)
    if not z_min <= lo < z_max:
        raise ConfigurationError(
            f"must be in [{z_min:g}, {z_max:g}) (inside the wall's z_min_m .. z_max_m), got {lo!r}",
            f"{path}.z_min_m",
        )
    hi = number(table, "z_max_m", path)
    if not lo < hi <= z_max:
        raise ConfigurationError(
            f"must be in (z_min_m = {lo:g}, {z_max:g}] (inside the wall's z_max_m), got {hi!r}",
            f"{path}.z_max_m",
        )
    return Opening(start=start, end=end, z_min=lo, z_max=hi)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Wall(Obstacle):
    """A wall from (x0, y0) to (x1, y1) (m), ``thickness`` (m), from ``z_min`` to ``z_max``
    (m), with up to :data:`MAX_OPENINGS` non-overlapping openings (module docstring).

    Parameter row (PARAM_WIDTH = 24 floats): ``[x0, y0, u_x, u_y, L, t, z_min, z_max]``
    then per opening slot, in order along the wall, ``[start, end, z_min, z_max]``; an unused
    slot is ``[L, L, z_min, z_max]`` (zero width: masked).
    """

    kind: ClassVar[str] = "wall"
    threat_rank: ClassVar[int] = 1  # terrain-like, with the cylinder and the box

    name: str = "wall"
    x0: float
    y0: float
    x1: float
    y1: float
    thickness: float
    z_min: float = 0.0
    z_max: float
    openings: tuple[Opening, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "openings", tuple(self.openings))

    # --- configuration ------------------------------------------------------------------

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Wall:
        """Keys: ``kind``, ``name``, ``x0_m``, ``y0_m``, ``x1_m``, ``y1_m`` (end points of the
        centre line, distinct), ``thickness_m`` (> 0), ``z_min_m`` (base, >= 0, default 0),
        ``z_max_m`` (top, > ``z_min_m``), ``openings`` (optional array of at most
        :data:`MAX_OPENINGS` tables ``{start_m, end_m, z_min_m, z_max_m}``: m along the wall
        from (x0_m, y0_m), ``0 <= start_m < end_m <= length``, and altitudes inside the
        wall's, ``z_min_m`` defaulting to the wall's base; openings may touch but not
        overlap, and must leave some of the wall)."""
        check_keys(table, KEYS, path)
        x0 = number(table, "x0_m", path)
        y0 = number(table, "y0_m", path)
        x1 = number(table, "x1_m", path)
        y1 = number(table, "y1_m", path)
        length = math.hypot(x1 - x0, y1 - y0)
        if not length > 0.0:
            raise ConfigurationError(
                "the end point (x1_m, y1_m) must differ from (x0_m, y0_m) (a wall of length "
                f"> 0), got ({x1!r}, {y1!r})",
                f"{path}.x1_m",
            )
        thickness = number(table, "thickness_m", path, positive=True)
        z_min = number(table, "z_min_m", path, default=0.0)
        if z_min < 0.0:
            raise ConfigurationError(
                f"must be >= 0 (base altitude), got {z_min!r}", f"{path}.z_min_m"
            )
        z_max = number(table, "z_max_m", path)
        if not z_max > z_min:
            raise ConfigurationError(
                f"must be > z_min_m = {z_min!r} (top above base), got {z_max!r}", f"{path}.z_max_m"
            )
        raw = table.get("openings", [])
        opath = f"{path}.openings"
        if not isinstance(raw, Sequence) or isinstance(raw, str | bytes):
            raise ConfigurationError(
                "must be an array of tables {start_m, end_m, z_min_m, z_max_m} "
                f"([[obstacles.openings]]), got {raw!r}",
                opath,
            )
        if len(raw) > MAX_OPENINGS:
            raise ConfigurationError(
                f"at most {MAX_OPENINGS} openings per wall, got {len(raw)} (split the wall into "
                "several walls)",
                opath,
            )
        openings = tuple(
            _opening(o, f"{opath}[{j}]", length, z_min, z_max) for j, o in enumerate(raw)
        )
        order = sorted(range(len(openings)), key=lambda j: openings[j].start)
        for i, j in zip(order, order[1:], strict=False):
            if openings[i].end > openings[j].start:
                raise ConfigurationError(
                    f"must be <= openings[{j}].start_m = {openings[j].start:g} (openings must "
                    f"not overlap along the wall), got {openings[i].end!r}",
                    f"{opath}[{i}].end_m",
                )
        wall = cls(
            name=display_name(table, path, "wall"),
            x0=x0,
            y0=y0,
            x1=x1,
            y1=y1,
            thickness=thickness,
            z_min=z_min,
            z_max=z_max,
            openings=openings,
        )
        if not wall.solid_rectangles():
            raise ConfigurationError("the openings leave nothing of the wall", opath)
        return wall

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """A 60 m wall, 1 m thick and 30 m tall, with a window and a door."""
        return {
            "kind": "wall",
            "name": "city wall",
            "x0_m": 100.0,
            "y0_m": -30.0,
            "x1_m": 100.0,
            "y1_m": 30.0,
            "thickness_m": 1.0,
            "z_min_m": 0.0,
            "z_max_m": 30.0,
            "openings": [
                {"start_m": 10.0, "end_m": 16.0, "z_min_m": 0.0, "z_max_m": 8.0},
                {"start_m": 26.0, "end_m": 34.0, "z_min_m": 16.0, "z_max_m": 24.0},
            ],
        }

    def to_config(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "x0_m": self.x0,
            "y0_m": self.y0,
            "x1_m": self.x1,
            "y1_m": self.y1,
            "thickness_m": self.thickness,
            "z_min_m": self.z_min,
            "z_max_m": self.z_max,
            "openings": [o.to_config() for o in self.openings],
        }

    # --- geometry -----------------------------------------------------------------------

    @property
    def length(self) -> float:
        """Length of the centre line (m)."""
        return math.hypot(self.x1 - self.x0, self.y1 - self.y0)

    @property
    def direction(self) -> np.ndarray:
        """Unit direction u (2,) of the centre line, from (x0, y0) to (x1, y1)."""
        return np.array([self.x1 - self.x0, self.y1 - self.y0]) / self.length

    @property
    def convex(self) -> bool:  # type: ignore[override]
        """A wall without openings is a box (convex); openings make it non-convex."""
        return not self.openings

    @property
    def top(self) -> float:
        """Highest altitude of the solid (m): ``z_max``."""
        return self.z_max

    def sorted_openings(self) -> tuple[Opening, ...]:
        """The openings in order along the wall."""
        return tuple(sorted(self.openings, key=lambda o: o.start))

    def envelope(self) -> SegmentEnvelope:
        """The slab without openings, which the leap / bypass terms read."""
        u = self.direction
        return SegmentEnvelope(
            x0=self.x0,
            y0=self.y0,
            ux=float(u[0]),
            uy=float(u[1]),
            length=self.length,
            half_thickness=0.5 * self.thickness,
            z_min=self.z_min,
            z_max=self.z_max,
        )

    def solid_rectangles(self) -> tuple[tuple[float, float, float, float], ...]:
        """The solid pieces of the face shape S: ``(a0, a1, z0, z1)`` (m along the wall, m
        altitude), the columns between openings and each opening's sill and lintel, without
        degenerate ones. The same pieces as :meth:`sdf`'s part 1, FCL and the figures."""
        out = []
        prev = 0.0
        for o in self.sorted_openings():
            out += [(prev, o.start, self.z_min, self.z_max)]
            out += [(o.start, o.end, self.z_min, o.z_min), (o.start, o.end, o.z_max, self.z_max)]
            prev = o.end
        out.append((prev, self.length, self.z_min, self.z_max))
        return tuple(r for r in out if r[1] - r[0] > 0.0 and r[3] - r[2] > 0.0)

    def parameter_row(self) -> np.ndarray:
        u = self.direction
        L = self.length
        row = [self.x0, self.y0, u[0], u[1], L, 0.5 * self.thickness, self.z_min, self.z_max]
        ops = self.sorted_openings()
        for i in range(MAX_OPENINGS):
            if i < len(ops):
                row += [ops[i].start, ops[i].end, ops[i].z_min, ops[i].z_max]
            else:
                row += [L, L, self.z_min, self.z_max]
        return self.padded_row(row)

    @staticmethod
    def sdf(px, py, pz, prm):
        """Exact signed distance (m) to the wall with its openings; negative inside.

        Three parts (module docstring): the distance to the face shape S outside it (over its
        solid rectangles), the depth inside it (outer rectangle and openings), and the
        extrusion over the thickness. ``NORM_EPS2`` under the roots keeps the gradient finite
        (shifts the distance by at most 2e-7 m).
        """
        dx = px - prm[0]
        dy = py - prm[1]
        a = dx * prm[2] + dy * prm[3]
        b = dy * prm[2] - dx * prm[3]
        length = prm[4]
        z0 = prm[6]
        z1 = prm[7]
        # distance of x to an interval [lo, hi] is max(lo - x, x - hi, 0)
        zf = fmax(fmax(z0 - pz, pz - z1), 0.0)  # to the full height (the columns)
        zf2 = zf * zf
        # part 1: squared distance to S's solid rectangles; o2: to the openings (part 2)
        d2 = _BIG
        o2 = _BIG
        prev = 0.0
        for i in range(MAX_OPENINGS):
            s = prm[8 + 4 * i]
            e = prm[9 + 4 * i]
            zl = prm[10 + 4 * i]
            zh = prm[11 + 4 * i]
            w = e - s
            qc = fmax(fmax(prev - a, a - s), 0.0)  # the column [prev, s] before the opening
            d2 = fmin(d2, select(s - prev > 0.0, qc * qc + zf2, _BIG))
            qo = fmax(fmax(s - a, a - e), 0.0)  # the opening's extent along the wall
            qo2 = qo * qo
            qs = fmax(fmax(z0 - pz, pz - zl), 0.0)  # its sill [z0, zl]
            d2 = fmin(d2, select(fmin(w, zl - z0) > 0.0, qo2 + qs * qs, _BIG))
            ql = fmax(fmax(zh - pz, pz - z1), 0.0)  # its lintel [zh, z1]
            d2 = fmin(d2, select(fmin(w, z1 - zh) > 0.0, qo2 + ql * ql, _BIG))
            qh = fmax(fmax(zl - pz, pz - zh), 0.0)  # the opening itself [zl, zh]
            o2 = fmin(o2, select(w > 0.0, qo2 + qh * qh, _BIG))
            prev = e
        qc = fmax(fmax(prev - a, a - length), 0.0)  # the last column [prev, L]
        d2 = fmin(d2, select(length - prev > 0.0, qc * qc + zf2, _BIG))
        # part 2: inside S, minus the distance to the outer boundary or the nearest opening
        outer = fmax(fmax(-a, a - length), fmax(z0 - pz, pz - z1))
        inside = fmax(outer, -sqrt(o2 + NORM_EPS2))
        s2 = select(d2 > 0.0, sqrt(d2 + NORM_EPS2), inside)
        # part 3: extrusion over |b| <= t
        qb = fabs(b) - prm[5]
        os_ = fmax(s2, 0.0)
        ob = fmax(qb, 0.0)
        return sqrt(os_ * os_ + ob * ob + NORM_EPS2) + fmin(fmax(s2, qb), 0.0)

    # --- avoidance terms ----------------------------------------------------------------

    def admitting_opening(
        self, a: float, z_values: Sequence[float], protection_radius: float
    ) -> Opening | None:
        """The opening that admits a UAV (``Opening.admits``) and contains abscissa ``a`` (m)
        and one of the altitudes ``z_values`` (m), or None."""
        for o in self.sorted_openings():
            if not o.admits(protection_radius) or not o.start <= a <= o.end:
                continue
            if any(o.z_min <= zv <= o.z_max for zv in z_values):
                return o
        return None

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """The opening rule, else eqs. 14-16 for the whole wall (module docstring).

        Parameters
        ----------
        state
            UAV kinematic state ``[x, y, v_h, psi, z, v_z]`` (m, m, m/s, rad, m, m/s) of the
            semi-decoupled model.
        settings
            :class:`swarmpc.framework.core.settings.MPCSettings`.

        Returns
        -------
        Activation
            Mode ``"off"``, ``"above"``, ``"below"``, ``"opening"``, ``"leap"`` or
            ``"bypass"``.
        """
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        rp = float(settings.protection_radius)
        env = self.envelope()
        vx, vy = v * math.sin(psi), v * math.cos(psi)
        ray_d = env.ray_distance(x, y, vx, vy, settings.ray_only)
        within = float(self.signed_distance(np.array([x, y, z]))) <= settings.detection_distance
        if z > self.z_max + rp:
            return Activation(within_detection=within, ray_distance=ray_d, mode="above")
        if z < self.z_min - rp:
            return Activation(within_detection=within, ray_distance=ray_d, mode="below")
        t_c = env.crossing(x, y, vx, vy, settings.ray_only)
        if not within or t_c is None:
            return Activation(within_detection=within, ray_distance=ray_d)
        a0, _ = env.local(x, y)
        va, _ = env.local_velocity(vx, vy)
        a_c = a0 + va * t_c
        if not -rp <= a_c <= self.length + rp:
            return Activation(within_detection=within, ray_distance=ray_d)
        opening = self.admitting_opening(a_c, (z, z + lam * t_c), rp)
        if opening is not None:
            band = rp + OPENING_MARGIN
            z_term = None
            if not opening.z_min + band <= z <= opening.z_max - band:
                z_term = (0.5 * (opening.z_min + opening.z_max), settings.obstacle_z_weight)
            return Activation(
                within_detection=True, ray_distance=ray_d, z_term=z_term, mode="opening"
            )
        return segment_avoidance(env, state, a_c, settings, ray_distance=ray_d)

    # --- exact geometry and drawing -----------------------------------------------------

    def _piece_frame(self) -> tuple[np.ndarray, np.ndarray]:
        u = self.direction
        rot = np.array([[u[0], -u[1], 0.0], [u[1], u[0], 0.0], [0.0, 0.0, 1.0]])
        return u, rot

    def fcl_geometry(self) -> list[tuple[Any, np.ndarray, np.ndarray]]:
        """One ``fcl.Box`` per solid rectangle (:meth:`solid_rectangles`), turned along the
        wall: their union is the wall."""
        fcl = require("fcl")
        u, rot = self._piece_frame()
        out = []
        for a0, a1, z0, z1 in self.solid_rectangles():
            c = np.array([self.x0, self.y0]) + 0.5 * (a0 + a1) * u
            geom = fcl.Box(a1 - a0, self.thickness, z1 - z0)
            out.append((geom, rot, np.array([c[0], c[1], 0.5 * (z0 + z1)])))
        return out

    def drawing_pieces(self) -> tuple[tuple[float, ...], ...]:
        """Solid pieces for figures: ``(x, y, a, b, yaw_rad, z_min, z_max)`` per solid
        rectangle, in the box convention of :mod:`swarmpc.obstacles.box` (``a`` along the
        wall, ``b`` across it, yaw measured like psi)."""
        u, _ = self._piece_frame()
        yaw = math.atan2(-u[1], u[0])  # the box x axis (cos yaw, -sin yaw) along u
        out = []
        for a0, a1, z0, z1 in self.solid_rectangles():
            c = np.array([self.x0, self.y0]) + 0.5 * (a0 + a1) * u
            out.append(
                (float(c[0]), float(c[1]), 0.5 * (a1 - a0), 0.5 * self.thickness, yaw, z0, z1)
            )
        return tuple(out)

    def describe(self) -> str:
        n = len(self.openings)
        ops = f", {n} opening{'s' if n != 1 else ''}" if n else ""
        return (
            f"wall {self.name} ({self.length:g} m x {self.thickness:g} m, "
            f"z {self.z_min:g}-{self.z_max:g} m{ops})"
        )

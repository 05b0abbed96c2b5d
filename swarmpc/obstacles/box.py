"""Box obstacle (a building or block), optionally rotated about the vertical axis.

Geometry
--------
The solid box ``|u| <= a``, ``|w| <= b``, ``z_min <= z <= z_max`` (m) in the box's own
horizontal axes around the centre (x, y): ``a`` (``half_width_x_m``) is the half-width along
the box's x axis, ``b`` (``half_width_y_m``) along its y axis.

Yaw convention
--------------
``yaw_deg`` turns the box about the vertical axis the way the UAV yaw psi of eq. 3 turns a
heading: measured from +Y towards +X (clockwise seen from above). The box's y axis points
along ``(sin yaw, cos yaw)`` (the direction a UAV with psi = yaw flies) and its x axis along
``(cos yaw, -sin yaw)``. At ``yaw_deg = 0`` the box is axis aligned (``a`` along world X);
at ``yaw_deg = 90`` its y axis is world +X and its x axis world -Y, so the half widths are
swapped: ``a`` lies along world Y and ``b`` along world X. A point at offset (dx, dy) from
the centre has box coordinates ``u = dx cos(yaw) - dy sin(yaw)``,
``w = dx sin(yaw) + dy cos(yaw)``.

Signed distance
---------------
Exact (:meth:`Box.sdf`, written over :mod:`swarmpc.framework.core.mathops`): the offset is
rotated into the box's axes, and with ``q = |(u, w, z - z_c)| - (a, b, h)`` the distance is
``|max(q, 0)|`` outside and ``max(q_u, q_w, q_z)`` inside. A rotation preserves distances,
so this is the Euclidean signed distance, 1-Lipschitz (the continuous clearance rows and
``swarmpc verify``'s bounds rely on that). ``NORM_EPS2`` under the root keeps the gradient
finite and adds 1e-7 m inside.

Avoidance terms
---------------
:meth:`Box.activation` reads a box as the paper's finite cylinder (eqs. 14-16), an obstacle
with a roof that can be leapt over or gone around: the **envelope** is the vertical cylinder
circumscribing the footprint, radius ``R^xy = sqrt(a^2 + b^2)`` (independent of the yaw), of
height ``z_max``. Its activation gives the horizontal barrier of eq. 14 around that circle
("bypass"), or the altitude term of eq. 15 towards ``z_max + R^p`` ("leap"), chosen by the
path lengths of eq. 16. The circle is conservative: the barrier keeps a UAV up to
``sqrt(a^2 + b^2) - min(a, b)`` m further from the long faces than needed; a long thin
obstacle is better a :class:`~swarmpc.obstacles.wall.Wall`. The hard clearance constraint
uses the exact :meth:`Box.sdf`, not the envelope. For boxes that (nearly) touch each other
(a wall built from boxes round a hole) :class:`swarmpc.obstacles.groups.ObstacleGroups` decides
the terms of the whole group at once.

Parameter row
-------------
``[x, y, z_c, a, b, h, cos(yaw), sin(yaw)]`` with ``z_c = (z_min + z_max) / 2`` and
``h = (z_max - z_min) / 2``, padded with zeros to ``PARAM_WIDTH``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.geometry import NORM_EPS2
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import fabs, fmax, fmin, sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import check_keys, display_name, number
from swarmpc.obstacles.cylinder import Cylinder

#: keys of a ``[[obstacles]]`` table of kind "box"
KEYS = {
    "kind",
    "name",
    "x_m",
    "y_m",
    "half_width_x_m",
    "half_width_y_m",
    "z_min_m",
    "z_max_m",
    "yaw_deg",
}


def box_axes(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World directions of a box's x and y axes for a yaw (rad) measured like psi.

    Returns
    -------
    ex, ey
        Unit vectors (2,): ``ex = (cos yaw, -sin yaw)``, ``ey = (sin yaw, cos yaw)``.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c, -s]), np.array([s, c])


def footprint_corners(x: float, y: float, a: float, b: float, yaw: float) -> np.ndarray:
    """Corners (4, 2) (m) of the rectangle of half widths ``a`` (box x), ``b`` (box y) around
    (x, y), turned by ``yaw`` (rad, measured like psi), counter-clockwise order."""
    ex, ey = box_axes(yaw)
    c = np.array([x, y])
    signs = ((1, 1), (-1, 1), (-1, -1), (1, -1))
    # (ex, ey) is a proper rotation of (X, Y): counter-clockwise stays counter-clockwise
    return np.array([c + sa * a * ex + sb * b * ey for sa, sb in signs])


@dataclasses.dataclass(frozen=True, kw_only=True)
class Box(Obstacle):
    """A box: centre (x, y) (m), half widths along its own x and y axes (m), base and top
    altitudes ``z_min`` < ``z_max`` (m), ``z_min >= 0``, and a yaw (deg, measured like the
    UAV yaw psi: from +Y towards +X; see the module docstring).

    Parameter row: ``[x, y, z_c, half_width_x, half_width_y, half_height, cos(yaw),
    sin(yaw)]``, padded with zeros to ``PARAM_WIDTH``.
    """

    kind: ClassVar[str] = "box"
    threat_rank: ClassVar[int] = 1  # a building ranks with the terrain-like cylinder
    convex: ClassVar[bool] = True

    name: str = "box"
    x: float
    y: float
    half_width_x: float
    half_width_y: float
    z_min: float = 0.0
    z_max: float
    yaw_deg: float = 0.0

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Box:
        """Keys: ``kind``, ``name``, ``x_m``, ``y_m`` (centre), ``half_width_x_m``,
        ``half_width_y_m`` (> 0, along the box's own axes), ``z_min_m`` (base, >= 0, default
        0), ``z_max_m`` (top, > ``z_min_m``), ``yaw_deg`` (default 0, measured like psi);
        all finite, in metres and degrees."""
        check_keys(table, KEYS, path)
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
        return cls(
            name=display_name(table, path, "box"),
            x=number(table, "x_m", path),
            y=number(table, "y_m", path),
            half_width_x=number(table, "half_width_x_m", path, positive=True),
            half_width_y=number(table, "half_width_y_m", path, positive=True),
            z_min=z_min,
            z_max=z_max,
            yaw_deg=number(table, "yaw_deg", path, default=0.0),
        )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """A 30 m x 20 m building, 25 m tall, turned by 30 deg."""
        return {
            "kind": "box",
            "name": "tower",
            "x_m": 120.0,
            "y_m": 40.0,
            "half_width_x_m": 15.0,
            "half_width_y_m": 10.0,
            "z_min_m": 0.0,
            "z_max_m": 25.0,
            "yaw_deg": 30.0,
        }

    def to_config(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "x_m": self.x,
            "y_m": self.y,
            "half_width_x_m": self.half_width_x,
            "half_width_y_m": self.half_width_y,
            "z_min_m": self.z_min,
            "z_max_m": self.z_max,
            "yaw_deg": self.yaw_deg,
        }

    @property
    def yaw(self) -> float:
        """Yaw (rad), measured like psi (from +Y towards +X)."""
        return math.radians(self.yaw_deg)

    def parameter_row(self) -> np.ndarray:
        zc = 0.5 * (self.z_min + self.z_max)
        hz = 0.5 * (self.z_max - self.z_min)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return self.padded_row([self.x, self.y, zc, self.half_width_x, self.half_width_y, hz, c, s])

    @staticmethod
    def sdf(px, py, pz, prm):
        """Exact signed distance (m) to the solid (rotated) box; negative inside.

        The offset from the centre is turned into the box's axes (``u``, ``w``: module
        docstring); with ``q = |(u, w, z - z_c)| - h`` per axis the distance is the norm of
        ``max(q, 0)`` outside (to the nearest face, edge or corner) and ``max(q_u, q_w, q_z)``
        inside (minus the distance to the nearest face). ``NORM_EPS2`` under the root keeps
        the gradient finite (adds 1e-7 m inside).
        """
        dx = px - prm[0]
        dy = py - prm[1]
        u = dx * prm[6] - dy * prm[7]
        w = dx * prm[7] + dy * prm[6]
        qx = fabs(u) - prm[3]
        qy = fabs(w) - prm[4]
        qz = fabs(pz - prm[2]) - prm[5]
        ox = fmax(qx, 0.0)
        oy = fmax(qy, 0.0)
        oz = fmax(qz, 0.0)
        outside = sqrt(ox * ox + oy * oy + oz * oz + NORM_EPS2)
        return outside + fmin(fmax(qx, fmax(qy, qz)), 0.0)

    # --- footprint and envelope ---------------------------------------------------------

    def corners(self) -> np.ndarray:
        """Footprint corners (4, 2) (m), counter-clockwise."""
        return footprint_corners(self.x, self.y, self.half_width_x, self.half_width_y, self.yaw)

    @property
    def top(self) -> float:
        """Highest altitude of the solid (m): ``z_max``."""
        return self.z_max

    @property
    def envelope_radius(self) -> float:
        """R^xy (m): radius of the circle circumscribing the footprint, sqrt(a^2 + b^2)."""
        return math.hypot(self.half_width_x, self.half_width_y)

    def envelope(self) -> Cylinder:
        """The circumscribing cylinder (radius R^xy, standing on z = 0, height z_max) whose
        eqs. 14-16 decide the avoidance terms; it contains the box."""
        return Cylinder(
            name=self.name, x=self.x, y=self.y, radius=self.envelope_radius, height=self.z_max
        )

    def above_footprint(self, x: float, y: float) -> bool:
        """The point (x, y) (m) lies over the box's (rotated) footprint rectangle."""
        ex, ey = box_axes(self.yaw)
        d = np.array([x - self.x, y - self.y])
        return abs(float(d @ ex)) <= self.half_width_x and abs(float(d @ ey)) <= self.half_width_y

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 14-16 of the envelope cylinder, gated by the box itself.

        Off when the box's surface is farther than d^d, or when the UAV flies more than R^p
        below an elevated base (mode ``"below"``); otherwise the envelope's decision: off more
        than R^p above the roof (``"above"``), else, when the horizontal velocity ray passes
        within R^p + R^xy of the centre (d^cs of eq. 14), ``"leap"`` towards ``z_max + R^p``
        (eq. 15) or ``"bypass"`` around the circle of radius R^xy (eq. 14), chosen by the path
        lengths of eq. 16. ``leap_when_above_footprint`` applies over the rectangle only: a
        UAV inside the circle but beside the faces is decided by eq. 16.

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
            The terms that are on at time k.
        """
        x, y, z = float(state[0]), float(state[1]), float(state[4])
        if settings.leap_when_above_footprint and not self.above_footprint(x, y):
            # inside the envelope circle but beside the faces: eq. 16 decides, not the rule
            # "already above the footprint leaps" (which would send a UAV flying past a tall
            # tower's face up its whole height)
            settings = dataclasses.replace(settings, leap_when_above_footprint=False)
        act = self.envelope().activation(state, settings)
        within = float(self.signed_distance(np.array([x, y, z]))) <= settings.detection_distance
        below = z < self.z_min - settings.protection_radius
        if within and not below:
            return act  # the envelope contains the box: it is within d^d as well
        return Activation(
            within_detection=within, ray_distance=act.ray_distance, mode="below" if below else "off"
        )

    # --- exact geometry and drawing -----------------------------------------------------

    def rotation(self) -> np.ndarray:
        """Rotation (3, 3) from the box's axes to the world: columns ex, ey, e_z."""
        ex, ey = box_axes(self.yaw)
        return np.array([[ex[0], ey[0], 0.0], [ex[1], ey[1], 0.0], [0.0, 0.0, 1.0]])

    def fcl_geometry(self) -> tuple[Any, np.ndarray, np.ndarray]:
        """``fcl.Box`` of the full side lengths, turned by the yaw, at the box's centre."""
        fcl = require("fcl")
        geom = fcl.Box(2.0 * self.half_width_x, 2.0 * self.half_width_y, self.z_max - self.z_min)
        centre = np.array([self.x, self.y, 0.5 * (self.z_min + self.z_max)])
        return geom, self.rotation(), centre

    def drawing_pieces(self) -> tuple[tuple[float, ...], ...]:
        """Solid pieces for figures: one ``(x, y, a, b, yaw_rad, z_min, z_max)``."""
        a, b = self.half_width_x, self.half_width_y
        return ((self.x, self.y, a, b, self.yaw, self.z_min, self.z_max),)

    def describe(self) -> str:
        yaw = f", yaw {self.yaw_deg:g} deg" if self.yaw_deg else ""
        return (
            f"box {self.name} ({2 * self.half_width_x:g} x {2 * self.half_width_y:g} m, "
            f"z {self.z_min:g}-{self.z_max:g} m{yaw})"
        )

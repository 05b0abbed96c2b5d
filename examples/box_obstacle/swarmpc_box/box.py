"""Axis-aligned box obstacle (a building) for swarmpc, registered through an entry point.

Geometry: the solid box ``|x - x_c| <= a``, ``|y - y_c| <= b``, ``z_min <= z <= z_max`` (m),
with ``a`` / ``b`` the half-widths along X / Y. Buildings stand on the ground (``z_min = 0``,
the default); ``z_min > 0`` is an elevated block that can be passed below.

Avoidance terms (:meth:`Box.activation`) read a building as the paper's finite cylinder
(eqs. 14-16), an obstacle with a top that can be leapt over or gone around: the **envelope**
is the vertical cylinder circumscribing the footprint, radius
``R^xy = sqrt(a^2 + b^2)``, of height ``z_max``. Its activation (the cylinder's own code) gives
the horizontal barrier of eq. 14 around that circle, or the leap term of eq. 15 towards
``z_max + R^p``, with the choice of eq. 16. The circle is conservative: the barrier keeps the
UAV at ``R^p`` from the circle, up to ``sqrt(a^2 + b^2) - min(a, b)`` m further from the walls
than needed; for an elongated building use several near-square boxes. The setting
``leap_when_above_footprint`` (a UAV already over the obstacle leaps) applies over the
rectangle, not the circle. The hard clearance constraint uses the exact box :meth:`Box.sdf`,
not the envelope.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from swarmpc.framework.errors import ConfigurationError
from swarmpc.framework.geometry import NORM_EPS2
from swarmpc.framework.mathops import fabs, fmax, fmin, sqrt
from swarmpc.framework.protocols import Activation, Obstacle
from swarmpc.obstacles._common import check_keys, name, number
from swarmpc.obstacles.cylinder import Cylinder

#: keys of a ``[[obstacles]]`` table of kind "box"
KEYS = {"kind", "name", "x_m", "y_m", "half_width_x_m", "half_width_y_m", "z_min_m", "z_max_m"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class Box(Obstacle):
    """An axis-aligned box: centre (x, y) (m), half-widths along X and Y (m), base and top
    altitudes ``z_min`` < ``z_max`` (m), ``z_min >= 0``.

    Parameter row: ``[x, y, z_c, half_width_x, half_width_y, half_height, 0, 0]`` with
    ``z_c = (z_min + z_max) / 2`` and ``half_height = (z_max - z_min) / 2``.
    """

    kind: ClassVar[str] = "box"
    threat_rank: ClassVar[int] = 1  # a building ranks with the terrain-like cylinder

    name: str = "box"
    x: float
    y: float
    half_width_x: float
    half_width_y: float
    z_min: float = 0.0
    z_max: float

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Box:
        """Keys: ``kind``, ``name``, ``x_m``, ``y_m`` (centre), ``half_width_x_m``,
        ``half_width_y_m`` (> 0), ``z_min_m`` (base, >= 0, default 0), ``z_max_m`` (top,
        > ``z_min_m``); all finite, in metres."""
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
            name=name(table, path, "box"),
            x=number(table, "x_m", path),
            y=number(table, "y_m", path),
            half_width_x=number(table, "half_width_x_m", path, positive=True),
            half_width_y=number(table, "half_width_y_m", path, positive=True),
            z_min=z_min,
            z_max=z_max,
        )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """A 30 m x 20 m building, 25 m tall."""
        return {
            "kind": "box",
            "name": "tower",
            "x_m": 120.0,
            "y_m": 40.0,
            "half_width_x_m": 15.0,
            "half_width_y_m": 10.0,
            "z_min_m": 0.0,
            "z_max_m": 25.0,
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
        }

    def parameter_row(self) -> np.ndarray:
        zc = 0.5 * (self.z_min + self.z_max)
        hz = 0.5 * (self.z_max - self.z_min)
        row = [self.x, self.y, zc, self.half_width_x, self.half_width_y, hz, 0.0, 0.0]
        return np.array(row, dtype=float)

    @staticmethod
    def sdf(px, py, pz, prm):
        """Exact signed distance (m) to the solid box; negative inside.

        With ``q = |p - c| - h`` per axis: outside, the norm of ``max(q, 0)`` (distance to the
        nearest face, edge or corner); inside, ``max(q_x, q_y, q_z)`` = minus the distance to
        the nearest face. ``NORM_EPS2`` under the root keeps the gradient finite (adds 1e-7 m
        inside).
        """
        qx = fabs(px - prm[0]) - prm[3]
        qy = fabs(py - prm[1]) - prm[4]
        qz = fabs(pz - prm[2]) - prm[5]
        ox = fmax(qx, 0.0)
        oy = fmax(qy, 0.0)
        oz = fmax(qz, 0.0)
        outside = sqrt(ox * ox + oy * oy + oz * oz + NORM_EPS2)
        return outside + fmin(fmax(qx, fmax(qy, qz)), 0.0)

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
        """The point (x, y) (m) lies over the box's footprint (the rectangle, not the circle)."""
        return abs(x - self.x) <= self.half_width_x and abs(y - self.y) <= self.half_width_y

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 14-16 of the envelope cylinder, gated by the box itself.

        Off when the box's surface is farther than d^d, or when the UAV flies more than R^p
        below an elevated base (mode ``"below"``); otherwise the envelope's decision: off more
        than R^p above the roof (``"above"``), else, when the horizontal velocity ray passes
        within R^p + R^xy of the centre (d^cs of eq. 14), ``"leap"`` towards ``z_max + R^p``
        (eq. 15) or ``"bypass"`` around the circle of radius R^xy (eq. 14), chosen by the path
        lengths of eq. 16. ``leap_when_above_footprint`` applies over the rectangle only: a
        UAV inside the circle but beside the walls is decided by eq. 16.

        Parameters
        ----------
        state
            UAV state ``[x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s) of the
            semi-decoupled model, like the built-in obstacles read it.
        settings
            :class:`swarmpc.framework.settings.MPCSettings`.
        """
        x, y, z = float(state[0]), float(state[1]), float(state[4])
        if settings.leap_when_above_footprint and not self.above_footprint(x, y):
            # inside the envelope circle but beside the walls: eq. 16 decides, not the rule
            # "already above the footprint leaps" (which would send a UAV flying past a tall
            # tower's wall up its whole height)
            settings = dataclasses.replace(settings, leap_when_above_footprint=False)
        act = self.envelope().activation(state, settings)
        within = float(self.signed_distance(np.array([x, y, z]))) <= settings.detection_distance
        below = z < self.z_min - settings.protection_radius
        if within and not below:
            return act  # the envelope contains the box: it is within d^d as well
        return Activation(
            within_detection=within, ray_distance=act.ray_distance, mode="below" if below else "off"
        )

    def fcl_geometry(self) -> tuple[Any, np.ndarray]:
        """``fcl.Box`` of the full side lengths, translated to the box's centre."""
        from swarmpc.framework.lazy import require

        fcl = require("fcl")
        geom = fcl.Box(2.0 * self.half_width_x, 2.0 * self.half_width_y, self.z_max - self.z_min)
        return geom, np.array([self.x, self.y, 0.5 * (self.z_min + self.z_max)])

    def describe(self) -> str:
        return (
            f"box {self.name} ({2 * self.half_width_x:g} x {2 * self.half_width_y:g} m, "
            f"z {self.z_min:g}-{self.z_max:g} m)"
        )

"""Hemispherical obstacle: the air-defence area of the paper (eqs. 17-18).

The upper half of a ball whose base plane lies at the centre's altitude z.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.geometry import (
    NORM_EPS2,
    ball_avoidance,
    ray_foot,
    section_radius,
    velocity_vector,
)
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import fmax, fmin, select, sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import Key, KeyTable


@dataclasses.dataclass(frozen=True, kw_only=True)
class Hemisphere(KeyTable, Obstacle):
    """Upper half-ball of ``radius`` (m) with base centre (x, y, z) (m).

    Parameter row: ``[x, y, z, radius]``, padded with zeros to ``PARAM_WIDTH``.
    """

    kind: ClassVar[str] = "hemisphere"
    threat_rank: ClassVar[int] = 2
    convex: ClassVar[bool] = True

    name: str = "hemisphere"
    x: float
    y: float
    z: float = 0.0
    radius: float

    #: scenario keys besides ``kind`` and ``name`` (KeyTable's from_config / to_config)
    CONFIG_KEYS: ClassVar[tuple[Key, ...]] = (
        Key("x_m", "x"),
        Key("y_m", "y"),
        Key("z_m", "z", default=0.0),
        Key("radius_m", "radius", positive=True),
    )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """The paper's air-defence area (Table 6)."""
        return {
            "kind": "hemisphere",
            "name": "air defence",
            "x_m": 565.0,
            "y_m": 160.0,
            "z_m": 0.0,
            "radius_m": 90.0,
        }

    def parameter_row(self) -> np.ndarray:
        return self.padded_row([self.x, self.y, self.z, self.radius])

    @staticmethod
    def sdf(px, py, pz, prm):
        """Exact signed distance to the solid half-ball (half-disk SDF in (r, z), revolved)."""
        dx = px - prm[0]
        dy = py - prm[1]
        dz = pz - prm[2]
        r = prm[3]
        rho2 = dx * dx + dy * dy
        dist = sqrt(rho2 + dz * dz + NORM_EPS2)
        above = select(dist >= r, dist - r, -fmin(r - dist, dz))
        qr = fmax(sqrt(rho2 + NORM_EPS2) - r, 0.0)
        below = sqrt(qr * qr + dz * dz + NORM_EPS2)
        return select(dz >= 0.0, above, below)

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 17-18: off when z_n (altitude of the point of the velocity ray closest to the
        centre; docs/paper_reading.md, eqs. 17-18) is below the base plane; else on when
        within d^d and d^hs < R^p + R_h. The xy term uses the section radius at z_i(k); the z
        term climbs away."""
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        p = np.array([x, y, z])
        c = np.array([self.x, self.y, self.z])
        foot, d_hs = ray_foot(p, velocity_vector(v, psi, lam), c, settings.ray_only)
        clearance = float(self.signed_distance(p))
        within = clearance <= settings.detection_distance
        z_n = float(foot[2])
        if not within or z_n < self.z or d_hs >= settings.protection_radius + self.radius:
            return Activation(within_detection=within, ray_distance=d_hs)
        r_xy = section_radius(self.radius, z - self.z) if z >= self.z else 0.0
        return ball_avoidance((self.x, self.y, self.z), r_xy, z, d_hs, settings)

    def fcl_geometry(self) -> tuple[Any, np.ndarray]:
        """The full sphere: FCL has no half-ball primitive (a convex mesh would not be exact).
        :mod:`swarmpc.obstacles.fcl_geometry` builds the exact half-ball from FCL pieces: the
        sphere above the base plane, a cylinder standing on the base disk below it, and the
        half-space z >= z_b for the depth inside (the max of the sphere and half-space
        distances is only a lower bound below the base plane outside the rim)."""
        fcl = require("fcl")
        return fcl.Sphere(self.radius), np.array([self.x, self.y, self.z])

    def fcl_base(self) -> tuple[float, Any]:
        """The base plane z_b and the cylinder of radius R on z_b <= z <= z_b + R standing on
        the base disk: for a point below the plane its nearest point of the cylinder is on
        the base disk, the half-ball's nearest point."""
        fcl = require("fcl")
        r = float(self.radius)
        return float(self.z), (fcl.Cylinder(r, r), np.array([self.x, self.y, self.z + 0.5 * r]))

"""Spherical obstacle: the early-warning area of the paper (Assumption 4, eqs. 12-13)."""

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
from swarmpc.framework.core.mathops import sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import Key, KeyTable


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sphere(KeyTable, Obstacle):
    """A ball of radius ``radius`` (m) centred at (x, y, z) (m).

    Parameter row: ``[x, y, z, radius]``, padded with zeros to ``PARAM_WIDTH``.
    """

    kind: ClassVar[str] = "sphere"
    threat_rank: ClassVar[int] = 3  # section 3.3 rule 1: sphere > hemisphere > cylinder
    convex: ClassVar[bool] = True

    name: str = "sphere"
    x: float
    y: float
    z: float
    radius: float

    #: scenario keys besides ``kind`` and ``name`` (KeyTable's from_config / to_config)
    CONFIG_KEYS: ClassVar[tuple[Key, ...]] = (
        Key("x_m", "x"),
        Key("y_m", "y"),
        Key("z_m", "z"),
        Key("radius_m", "radius", positive=True),
    )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """The paper's early-warning area (Table 6)."""
        return {
            "kind": "sphere",
            "name": "early warning",
            "x_m": 695.0,
            "y_m": 305.0,
            "z_m": 63.0,
            "radius_m": 60.0,
        }

    def parameter_row(self) -> np.ndarray:
        return self.padded_row([self.x, self.y, self.z, self.radius])

    @staticmethod
    def sdf(px, py, pz, prm):
        """|p - c| - R."""
        dx = px - prm[0]
        dy = py - prm[1]
        dz = pz - prm[2]
        return sqrt(dx * dx + dy * dy + dz * dz + NORM_EPS2) - prm[3]

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 12-13: on when within d^d and the velocity ray passes within R^p + R_s."""
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        p = np.array([x, y, z])
        c = np.array([self.x, self.y, self.z])
        clearance = float(np.linalg.norm(p - c)) - self.radius
        within = clearance <= settings.detection_distance
        _, d_ss = ray_foot(p, velocity_vector(v, psi, lam), c, settings.ray_only)
        if not within or d_ss >= settings.protection_radius + self.radius:
            return Activation(within_detection=within, ray_distance=d_ss)
        r_xy = section_radius(self.radius, z - self.z)
        return ball_avoidance((self.x, self.y, self.z), r_xy, z, d_ss, settings)

    def fcl_geometry(self) -> tuple[Any, np.ndarray]:
        fcl = require("fcl")
        return fcl.Sphere(self.radius), np.array([self.x, self.y, self.z])

"""Spherical obstacle: the early-warning area of the paper (Assumption 4, eqs. 12-13)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.geometry import (
    NORM_EPS2,
    ball_avoidance,
    ray_foot,
    section_radius,
    velocity_vector,
)
from swarmpc.framework.mathops import sqrt
from swarmpc.framework.protocols import Activation, Obstacle
from swarmpc.obstacles._common import check_keys, name, number


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sphere(Obstacle):
    """A ball of radius ``radius`` (m) centred at (x, y, z) (m).

    Parameter row: ``[x, y, z, radius, 0, 0, 0, 0]``.
    """

    kind: ClassVar[str] = "sphere"
    threat_rank: ClassVar[int] = 3  # section 3.3 rule 1: sphere > hemisphere > cylinder

    name: str = "sphere"
    x: float
    y: float
    z: float
    radius: float

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Sphere:
        """Keys: ``kind``, ``name``, ``x_m``, ``y_m``, ``z_m``, ``radius_m``."""
        check_keys(table, {"kind", "name", "x_m", "y_m", "z_m", "radius_m"}, path)
        return cls(
            name=name(table, path, "sphere"),
            x=number(table, "x_m", path),
            y=number(table, "y_m", path),
            z=number(table, "z_m", path),
            radius=number(table, "radius_m", path, positive=True),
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

    def to_config(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "name": self.name,
            "x_m": self.x,
            "y_m": self.y,
            "z_m": self.z,
            "radius_m": self.radius,
        }

    def parameter_row(self) -> np.ndarray:
        return np.array([self.x, self.y, self.z, self.radius, 0, 0, 0, 0], dtype=float)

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
        from swarmpc.framework.lazy import require

        fcl = require("fcl")
        return fcl.Sphere(self.radius), np.array([self.x, self.y, self.z])

"""Cylindrical obstacle standing on z = 0, finite or infinite height (eqs. 14-16).

Jungles and mountains are finite cylinders (leap over or bypass, eq. 16); thunderstorm cells
have infinite height and can only be bypassed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.geometry import NORM_EPS2, ray_foot
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import fabs, fmax, fmin, select, sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import Key, KeyTable

#: height used for the FCL geometry of an infinite cylinder (m); any UAV altitude is far below
FCL_INFINITE_HEIGHT = 1.0e5


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cylinder(KeyTable, Obstacle):
    """A vertical cylinder of ``radius`` (m) around (x, y), occupying 0 <= z <= height.

    ``height = inf`` is a cylinder of unlimited height (occupying every z).
    Parameter row: ``[x, y, radius, height (0 if infinite), is_infinite]``, padded with zeros
    to ``PARAM_WIDTH``.
    """

    kind: ClassVar[str] = "cylinder"
    threat_rank: ClassVar[int] = 1
    convex: ClassVar[bool] = True

    name: str = "cylinder"
    x: float
    y: float
    radius: float
    height: float

    @property
    def infinite(self) -> bool:
        """Unlimited height (a thunderstorm cell of the paper)."""
        return math.isinf(self.height)

    #: scenario keys besides ``kind`` and ``name`` (KeyTable's from_config / to_config)
    CONFIG_KEYS: ClassVar[tuple[Key, ...]] = (
        Key("x_m", "x"),
        Key("y_m", "y"),
        Key("radius_m", "radius", positive=True),
        Key("height_m", "height", positive=True, allow_inf=True),
    )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """The paper's mountain area 2 (Table 6)."""
        return {
            "kind": "cylinder",
            "name": "mountain 2",
            "x_m": 615.0,
            "y_m": 60.0,
            "radius_m": 45.0,
            "height_m": 30.0,
        }

    def parameter_row(self) -> np.ndarray:
        h = 0.0 if self.infinite else self.height
        return self.padded_row([self.x, self.y, self.radius, h, 1.0 if self.infinite else 0.0])

    @staticmethod
    def sdf(px, py, pz, prm):
        """Exact signed distance to the solid cylinder (2-D box SDF in (r, z), revolved)."""
        dx = px - prm[0]
        dy = py - prm[1]
        qr = sqrt(dx * dx + dy * dy + NORM_EPS2) - prm[2]
        half = 0.5 * prm[3]
        qz = fabs(pz - half) - half
        outside = sqrt(fmax(qr, 0.0) * fmax(qr, 0.0) + fmax(qz, 0.0) * fmax(qz, 0.0) + NORM_EPS2)
        finite = outside + fmin(fmax(qr, qz), 0.0)
        return select(prm[4] > 0.5, qr, finite)

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 14-16 with the project's readings (docs/paper_reading.md, eqs. 14-16).

        Off when z_i(k) > h + R^p (eq. 14 first case); otherwise on when the obstacle is
        within d^d and the horizontal velocity ray passes within R^p + R_c of its axis (d^cs).
        Infinite height: bypass (xy term). Finite height: leap (z term of eq. 15) when the
        leap-over path d^t is shorter than the bypass path d^a, or when the UAV is already
        above the footprint (``leap_when_above_footprint``); else bypass.
        """
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        rp = settings.protection_radius
        pxy = np.array([x, y])
        cxy = np.array([self.x, self.y])
        _, d_cs = ray_foot(
            pxy, np.array([v * math.sin(psi), v * math.cos(psi)]), cxy, settings.ray_only
        )
        clearance = float(self.signed_distance(np.array([x, y, z])))
        within = clearance <= settings.detection_distance
        if not self.infinite and z > self.height + rp:
            return Activation(within_detection=within, ray_distance=d_cs, mode="above")
        if not within or d_cs >= rp + self.radius:
            return Activation(within_detection=within, ray_distance=d_cs)
        d_xy = float(np.linalg.norm(pxy - cxy))
        if not self.infinite:
            r, h = self.radius, self.height
            if settings.leap_when_above_footprint and d_xy < r:
                leap = True
            else:
                d_t = 2 * r + 2 * math.sqrt((h - z) ** 2 + (d_xy - r) ** 2)  # eq. 16
                d_a = math.pi * r + 2 * (d_xy - r)  # eq. 16
                leap = d_t < d_a
            if leap:
                z_floor = max(z, settings.cylinder_weight_min_altitude)
                weight = settings.r_obs_z * ((h + rp) / z_floor) ** 2  # r_c^z of eq. 15
                return Activation(
                    within_detection=True, ray_distance=d_cs, z_term=(h + rp, weight), mode="leap"
                )
        return Activation(
            within_detection=True,
            ray_distance=d_cs,
            xy_term=(self.x, self.y, self.radius),
            mode="bypass",
        )

    def fcl_geometry(self) -> tuple[Any, np.ndarray]:
        fcl = require("fcl")
        if self.infinite:
            h = FCL_INFINITE_HEIGHT
            return fcl.Cylinder(self.radius, 2 * h), np.array([self.x, self.y, 0.0])
        return fcl.Cylinder(self.radius, self.height), np.array([self.x, self.y, self.height / 2])

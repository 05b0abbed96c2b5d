"""Axis-aligned ellipsoid obstacle for swarmpc, registered through an entry point.

Geometry: the solid ellipsoid ``(dx/a)^2 + (dy/b)^2 + (dz/c)^2 <= 1`` around the centre
(x, y, z) (m), semi-axes ``a``, ``b``, ``c`` (m) along X, Y, Z: a threat or weather volume
that is wider than it is tall.

Signed distance: a conservative bound, not the exact distance
----------------------------------------------------------------
The exact distance from a point to an ellipsoid is the root of a sixth-degree polynomial; it
has no closed form that could be written once over :mod:`swarmpc.framework.core.mathops` and
differentiated by CasADi. :meth:`Ellipsoid.sdf` is instead

    g(p) = m (k(p) - 1),   k(p) = |((x - x_c) / a, (y - y_c) / b, (z - z_c) / c)|,
    m = min(a, b, c).

``k`` is a norm of a linear map whose gradient has length at most ``1 / m``, so ``g`` is
1-Lipschitz (the continuous clearance rows of the planner and ``swarmpc verify``'s bounds rely
on that); it is 0 exactly on the surface. Hence outside the ellipsoid ``g`` never exceeds the
true distance (``g(p) <= g(s) + |p - s| = |p - s|`` for the nearest surface point s): a
clearance constraint ``g >= R^p`` keeps the true clearance at least R^p. It is exact along the
shortest semi-axis (and for a sphere), and conservative elsewhere: near the surface at the end
of a longer semi-axis ``r`` the true distance is ``r / m`` times ``g``, so the planner keeps up
to ``(max / min semi-axis) R^p`` from those parts. Inside, ``g`` is negative (the sign is
exact) but shallower than the true depth. ``NORM_EPS2`` under the root keeps the gradient
finite at the centre.

Avoidance terms (:meth:`Ellipsoid.activation`): the paper's sphere rules (eqs. 12-13) on the
bounding sphere of radius ``max(a, b, c)``: on within the detection distance (measured to the
bounding sphere) when the 3-D
velocity ray passes within R^p + max(a, b, c) of the centre; the horizontal barrier around the
circle circumscribing the horizontal section at the UAV's altitude (radius
``max(a, b) sqrt(1 - (dz / c)^2)``, off when the plane misses the ellipsoid), and the altitude
term towards ``z +/- Delta h`` (away from the centre).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np
from swarmpc.framework.core.geometry import NORM_EPS2, ball_avoidance, ray_foot, velocity_vector
from swarmpc.framework.core.mathops import sqrt
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.framework.core.schema import Key, KeyTable


@dataclasses.dataclass(frozen=True, kw_only=True)
class Ellipsoid(KeyTable, Obstacle):
    """An axis-aligned ellipsoid: centre (x, y, z) (m), semi-axes ``a``, ``b``, ``c`` (m)
    along X, Y and Z.

    Parameter row: ``[x, y, z, a, b, c, min(a, b, c)]``, padded with zeros to
    ``PARAM_WIDTH``.
    """

    kind: ClassVar[str] = "ellipsoid"
    threat_rank: ClassVar[int] = 3  # a threat volume ranks with the paper's sphere
    convex: ClassVar[bool] = True

    name: str = "ellipsoid"
    x: float
    y: float
    z: float
    a: float
    b: float
    c: float

    #: scenario keys besides ``kind`` and ``name`` (KeyTable's from_config / to_config)
    CONFIG_KEYS: ClassVar[tuple[Key, ...]] = (
        Key("x_m", "x"),
        Key("y_m", "y"),
        Key("z_m", "z"),
        Key("semi_axis_x_m", "a", positive=True),
        Key("semi_axis_y_m", "b", positive=True),
        Key("semi_axis_z_m", "c", positive=True),
    )

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """A storm cell 120 m x 80 m wide and 50 m tall."""
        return {
            "kind": "ellipsoid",
            "name": "storm cell",
            "x_m": 350.0,
            "y_m": 60.0,
            "z_m": 20.0,
            "semi_axis_x_m": 60.0,
            "semi_axis_y_m": 40.0,
            "semi_axis_z_m": 25.0,
        }

    @property
    def semi_axes(self) -> tuple[float, float, float]:
        """(a, b, c) (m)."""
        return self.a, self.b, self.c

    def parameter_row(self) -> np.ndarray:
        return self.padded_row(
            [self.x, self.y, self.z, self.a, self.b, self.c, min(self.semi_axes)]
        )

    @staticmethod
    def sdf(px, py, pz, prm):
        """Conservative 1-Lipschitz signed distance (m): ``min(a, b, c) (k - 1)`` with ``k``
        the normalised radius (module docstring); exact along the shortest semi-axis, never
        above the true distance outside, negative exactly inside."""
        u = (px - prm[0]) / prm[3]
        v = (py - prm[1]) / prm[4]
        w = (pz - prm[2]) / prm[5]
        return prm[6] * (sqrt(u * u + v * v + w * w + NORM_EPS2) - 1.0)

    def section_radius(self, z: float) -> float:
        """Radius (m) of the circle circumscribing the horizontal section at altitude ``z``
        (m): ``max(a, b) sqrt(1 - (dz / c)^2)``, 0 when the plane misses the ellipsoid."""
        dz = (z - self.z) / self.c
        return max(self.a, self.b) * math.sqrt(1.0 - dz * dz) if abs(dz) < 1.0 else 0.0

    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Eqs. 12-13 on the bounding sphere (module docstring).

        Parameters
        ----------
        state
            UAV state ``[x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s) of the
            semi-decoupled model.
        settings
            :class:`swarmpc.framework.core.settings.MPCSettings`.
        """
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        p = np.array([x, y, z])
        c = np.array([self.x, self.y, self.z])
        # detection on the bounding sphere (a lower bound of the true distance, much closer to
        # it far away than the sdf bound, which would detect a long ellipsoid from afar)
        far = float(np.linalg.norm(p - c)) - max(self.semi_axes)
        within = far <= settings.detection_distance
        _, d_ss = ray_foot(p, velocity_vector(v, psi, lam), c, settings.ray_only)
        if not within or d_ss >= settings.protection_radius + max(self.semi_axes):
            return Activation(within_detection=within, ray_distance=d_ss)
        return ball_avoidance((self.x, self.y, self.z), self.section_radius(z), z, d_ss, settings)

    def fcl_geometry(self) -> tuple[Any, np.ndarray]:
        """``fcl.Ellipsoid(a, b, c)`` at the centre (FCL's distance to it is GJK's: about
        1e-7 m off outside; its penetration depth inside is not the depth)."""
        from swarmpc.framework.core.lazy import require

        fcl = require("fcl")
        return fcl.Ellipsoid(self.a, self.b, self.c), np.array([self.x, self.y, self.z])

    def describe(self) -> str:
        return (
            f"ellipsoid {self.name} (semi-axes {self.a:g} x {self.b:g} x {self.c:g} m at "
            f"z {self.z:g} m)"
        )

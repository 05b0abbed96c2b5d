"""Workspace bounds: ground, ceiling and an optional horizontal box (scenario ``[workspace]``).

The paper flies in relative altitudes and its leader dives to z = -4 m, so it has no ground;
a real course has one. ``[workspace]`` keys (all optional, metres):

``z_min_m`` / ``z_max_m``
    Ground and ceiling: every UAV position must satisfy ``z_min + R^p <= z <= z_max - R^p``
    (the protection radius R^p applies to the ground as to any obstacle).
``x_min_m``, ``x_max_m``, ``y_min_m``, ``y_max_m``
    Horizontal box, same rule with R^p.

A missing key is an unbounded side (``-inf`` / ``+inf``). The bounds are hard rows of the MPC
problem for every solver (:mod:`swarmpc.framework.core.kernel`), are checked by ``swarmpc verify``
and are drawn in the figures.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError

#: the keys of ``[workspace]``, in the order of :meth:`Workspace.row`
KEYS = ("x_min_m", "x_max_m", "y_min_m", "y_max_m", "z_min_m", "z_max_m")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Workspace:
    """Axis-aligned bounds of the flyable space (m); infinite sides are unbounded."""

    x_min: float = -math.inf
    x_max: float = math.inf
    y_min: float = -math.inf
    y_max: float = math.inf
    z_min: float = -math.inf
    z_max: float = math.inf

    def __post_init__(self) -> None:
        for axis in "xyz":
            lo, hi = getattr(self, f"{axis}_min"), getattr(self, f"{axis}_max")
            for side, v in (("min", lo), ("max", hi)):
                if isinstance(v, bool) or not isinstance(v, int | float) or math.isnan(v):
                    raise ConfigurationError(
                        f"must be a number, got {v!r}", f"workspace.{axis}_{side}_m"
                    )
            if not hi > lo:
                raise ConfigurationError(
                    f"must be > {axis}_min_m = {lo!r}, got {hi!r}", f"workspace.{axis}_max_m"
                )

    @property
    def bounded(self) -> bool:
        """True when at least one side is finite."""
        return any(math.isfinite(v) for v in self.row())

    def row(self) -> np.ndarray:
        """``[x_min, x_max, y_min, y_max, z_min, z_max]`` (m), shape (6,)."""
        return np.array(
            [self.x_min, self.x_max, self.y_min, self.y_max, self.z_min, self.z_max], dtype=float
        )

    def margins(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) of ``points`` (..., 3) to each side, positive inside, shape (..., 6):
        ``x - x_min, x_max - x, y - y_min, y_max - y, z - z_min, z_max - z`` (inf for an
        unbounded side)."""
        p = np.asarray(points, dtype=float)
        r = self.row()
        return np.stack(
            [
                p[..., 0] - r[0],
                r[1] - p[..., 0],
                p[..., 1] - r[2],
                r[3] - p[..., 1],
                p[..., 2] - r[4],
                r[5] - p[..., 2],
            ],
            axis=-1,
        )

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Smallest margin over the six sides (m), shape (...,); inf when unbounded."""
        return np.min(self.margins(points), axis=-1)

    def describe(self) -> str:
        """The finite bounds in one line, e.g. ``z >= 0 m, 0 <= x <= 800 m``."""
        parts = []
        for axis in "xyz":
            lo, hi = getattr(self, f"{axis}_min"), getattr(self, f"{axis}_max")
            if math.isfinite(lo) and math.isfinite(hi):
                parts.append(f"{lo:g} <= {axis} <= {hi:g} m")
            elif math.isfinite(lo):
                parts.append(f"{axis} >= {lo:g} m")
            elif math.isfinite(hi):
                parts.append(f"{axis} <= {hi:g} m")
        return ", ".join(parts) or "unbounded"

    def to_config(self) -> dict[str, float]:
        """The finite sides as ``[workspace]`` keys."""
        return {k: float(v) for k, v in zip(KEYS, self.row(), strict=True) if math.isfinite(v)}


#: no bounds (the paper)
UNBOUNDED = Workspace()

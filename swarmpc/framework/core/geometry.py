"""Activation geometry at time k shared by the obstacle primitives (eqs. 13, 14, 17, 18).

Everything here is numeric (numpy, one UAV at a time): it decides which terms of the MPC
problem are on before the solve.
"""

from __future__ import annotations

import math

import numpy as np

from swarmpc.framework.core.protocols import Activation

#: added under square roots of norms so that their derivative stays finite at 0 (m^2);
#: shifts a distance by at most 1e-7 m.
NORM_EPS2 = 1e-14
#: the largest shift of a distance by NORM_EPS2: sqrt(NORM_EPS2) (m)
NORM_BIAS_M = NORM_EPS2**0.5


def velocity_vector(v: float, psi: float, lam: float) -> np.ndarray:
    """3-D velocity (m/s) of a UAV with speed v, yaw psi (from +Y towards +X) and climb lam."""
    return np.array([v * math.sin(psi), v * math.cos(psi), lam])


def ray_foot(
    p: np.ndarray, vel: np.ndarray, c: np.ndarray, ray_only: bool = True
) -> tuple[np.ndarray, float]:
    """Point of the velocity line (or ray) through ``p`` closest to ``c``, and its distance.

    Parameters
    ----------
    p, vel, c
        Position (m), velocity (m/s) and obstacle centre (m), each of the same dimension (2 or
        3).
    ray_only
        Restrict to the half-line ahead of the UAV ("ray, not line": docs/paper_reading.md,
        eqs. 12-18).

    Returns
    -------
    foot, distance
        The closest point and its distance to ``c``. This is Gamma/|V| (eq. 13),
        Lambda/|V| (eq. 18) or d^cs (eq. 14, in the plane) when the foot lies ahead.
    """
    p = np.asarray(p, float)
    vel = np.asarray(vel, float)
    c = np.asarray(c, float)
    vv = float(vel @ vel)
    t = 0.0 if vv == 0.0 else -float((p - c) @ vel) / vv
    if ray_only:
        t = max(t, 0.0)
    foot = p + t * vel
    return foot, float(np.linalg.norm(foot - c))


def section_radius(radius: float, dz: float) -> float:
    """Radius (m) of the horizontal section of a ball of ``radius`` at height ``dz`` from its
    centre: R^xy = (R^2 - dz^2)^(1/2) (eqs. 12, 17); 0 when the plane misses it."""
    return math.sqrt(radius * radius - dz * dz) if abs(dz) < radius else 0.0


def delta_h_target(z: float, z_centre: float, delta_h: float, rule: str) -> float:
    """Altitude target z_i(k) + Delta h of eqs. 13 and 18 with the sign rule of
    docs/paper_reading.md, eqs. 13 and 18.

    ``rule="away_from_centre"``: climb when the UAV is at or above the obstacle's centre,
    descend when below it; ``rule="up"``: always climb (the literal sign).
    """
    if rule == "up" or z >= z_centre:
        return z + delta_h
    return z - delta_h


def ball_avoidance(
    centre: tuple[float, float, float], r_xy: float, z: float, ray_distance: float, settings
) -> Activation:
    """Activation of a ball-like obstacle whose avoidance is on (eqs. 12-13 and 17-18).

    The xy term uses the horizontal section radius ``r_xy`` at the UAV's altitude (off when
    the plane misses the obstacle, ``r_xy == 0``); the z term pulls towards z_i(k) +/- Delta h
    with the sign rule of docs/paper_reading.md, eqs. 13 and 18, and weight
    r^z (Delta h / (0.1 Delta lambda_max))^2.
    """
    cx, cy, cz = centre
    zt = delta_h_target(z, cz, settings.delta_h, settings.delta_h_sign)
    return Activation(
        within_detection=True,
        ray_distance=ray_distance,
        xy_term=(cx, cy, r_xy) if r_xy > 0.0 else None,
        z_term=(zt, settings.obstacle_z_weight),
        mode="avoid",
    )

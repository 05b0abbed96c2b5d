"""Exact geometric checks of the obstacles through python-fcl (independent of the analytic sdf).

The analytic ``Obstacle.sdf`` is the one geometry used by costs, constraints and reported
clearances; this module recomputes the same quantities with FCL queries only, so that tests
and validation can check one against the other.

API
---
:func:`fcl_pieces`
    The obstacle's ``fcl_geometry()`` as a list of ``(geometry, fcl.Transform)`` pieces.
:func:`collision_objects`
    One ``fcl.CollisionObject`` per piece, cached per obstacle; their union is the solid.
:func:`collision_object`
    The first of them (the whole solid for a single-piece obstacle).
:func:`fcl_signed_distance`
    Signed distance of points (..., 3) to the obstacle's surface (m), negative inside.
:func:`fcl_collides`
    Whether a ball (a UAV protection sphere of radius R^p) intersects the obstacle.

How the distances are obtained (python-fcl 0.7.0.11, measured)
--------------------------------------------------------------
A point is an ``fcl.Sphere(0.0)`` translated to it (FCL accepts radius 0; nothing is
subtracted).

* Outside: ``fcl.distance`` with ``enable_signed_distance=False``. For sphere-sphere and
  sphere-cylinder pairs FCL then uses its closed-form narrow phase. Against the analytic sdf
  the difference is at most 7.6e-12 m on the paper's obstacles (5000 random points each); it
  is the analytic sdf's own ``NORM_EPS2`` regularisation near the faces of a finite cylinder
  (1e-14 m for spheres, the hemisphere and infinite cylinders). Do NOT enable
  ``enable_signed_distance``: that path runs GJK/EPA and is off by about 1e-6 m (9.3e-7 m
  measured for a point 3.6 m from a ball of radius 10).
* Inside: ``fcl.distance`` returns -1 (collision); the distance to the surface is the contact
  ``penetration_depth`` of ``fcl.collide`` with ``enable_contact=True`` (again closed form for
  sphere-sphere and sphere-cylinder, including the top and bottom faces of a finite cylinder).
  Measured agreement with the analytic sdf: 1.0e-7 m inside finite cylinders, where the
  analytic sdf is the one that is off (it adds ``sqrt(NORM_EPS2)`` = 1e-7 m inside; FCL gives
  e.g. exactly -2 at 2 m inside the side), 2e-14 m otherwise.
* Boxes (:class:`~swarmpc.obstacles.box.Box`, turned by their yaw through the piece's
  rotation) use FCL's sphere-box narrow phase, closed form as well: measured agreement with
  the analytic sdf 1e-12 m outside, 1e-7 m inside.
* Several pieces (a wall: one ``fcl.Box`` per solid rectangle around its openings): the
  distance outside is the smallest distance to a piece, which is the exact distance to their
  union. Inside, FCL gives minus the largest penetration depth into one piece; where pieces
  meet that is less deep than the exact depth into the union (the analytic wall sdf is exact
  inside as well), so the two agree outside and in sign, and inside a thin wall also in
  value (the nearest face is then a face of every piece containing the point).
* Infinite cylinders are the long finite ``fcl.Cylinder`` of ``FCL_INFINITE_HEIGHT`` built by
  :meth:`Cylinder.fcl_geometry`; exact for any |z| well below 1e5 m.
* Hemisphere (upper half-ball H = ball B intersected with {z >= z_b}): FCL has no such
  primitive; it is assembled from three FCL pieces, each used only where it is exact:

  - above the base plane and outside: distance to the full sphere B (the nearest point of B
    to a point above the plane lies on the segment to the centre, hence in H);
  - below the base plane: distance to a "base slab", an ``fcl.Cylinder`` of radius R occupying
    z_b <= z <= z_b + R; for a point below the plane its nearest point lies on the slab's
    bottom face, i.e. on the base disk, so this is the exact distance to H;
  - inside H: min(penetration depth into B, penetration depth into the half-space
    {z >= z_b}) (an ``fcl.Halfspace``, used with ``fcl.collide`` only: ``fcl.distance`` to a
    ``Halfspace`` crashes python-fcl 0.7.0.11 with a segmentation fault).

  Ball test: a ball centred at or above the base plane meets H iff it meets B; centred below,
  iff it meets the base slab (same argument).

Measured on the paper's eight obstacles (Table 6; 200, and 5000, seeded random points in a
box 30 % larger than each, inside and outside): max |fcl_signed_distance - signed_distance| =
1.0e-7 m (tests/test_obstacles.py asserts 1e-6); ``fcl_collides`` agreed with
``signed_distance(center) < radius`` for every ball not within 1e-6 m of touching.

FCL is imported lazily (:func:`swarmpc.framework.core.lazy.require`), so ``import swarmpc`` does not
import it.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import numpy as np

from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.protocols import Obstacle


@dataclasses.dataclass(frozen=True)
class _Parts:
    """FCL objects of one obstacle: one object per piece, and for a solid cut by its base
    plane (``Obstacle.fcl_base``: a hemisphere) the base pieces."""

    objects: tuple[Any, ...]
    base_slab: Any = None  # Obstacle.fcl_base's piece (hemisphere: cylinder on the base disk)
    upper_half: Any = None  # the half-space z >= z_b
    base_z: float = 0.0

    @property
    def main(self) -> Any:
        return self.objects[0]


def _fcl() -> Any:
    return require("fcl")


def _transform(fcl: Any, piece: Any) -> tuple[Any, Any]:
    """``(geometry, translation)`` or ``(geometry, rotation, translation)`` -> (geometry,
    fcl.Transform); ValueError when malformed."""
    if not isinstance(piece, tuple | list) or len(piece) not in (2, 3) or piece[0] is None:
        raise ValueError(
            "a piece must be (geometry, translation (3,)) or (geometry, rotation (3, 3), "
            f"translation (3,)), got {piece!r}"
        )
    t = np.asarray(piece[-1], dtype=float)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"translation must be 3 finite numbers, got {piece[-1]!r}")
    if len(piece) == 2:
        return piece[0], fcl.Transform(t)
    r = np.asarray(piece[1], dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"rotation must be a finite (3, 3) matrix, got {piece[1]!r}")
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0.0:
        raise ValueError(f"rotation must be a proper rotation matrix, got {piece[1]!r}")
    return piece[0], fcl.Transform(r, t)


def fcl_pieces(obstacle: Obstacle) -> list[tuple[Any, Any]]:
    """The obstacle's ``fcl_geometry()`` as pieces ``(geometry, fcl.Transform)``.

    ``fcl_geometry()`` returns one piece or a list of pieces, each ``(geometry, translation
    (3,))`` or ``(geometry, rotation (3, 3), translation (3,))`` (see
    :meth:`swarmpc.framework.core.protocols.Obstacle.fcl_geometry`); ValueError when malformed or
    empty.
    """
    fcl = _fcl()
    res = obstacle.fcl_geometry()
    pieces = list(res) if isinstance(res, list) else [res]
    if not pieces:
        raise ValueError("fcl_geometry() returned no piece")
    return [_transform(fcl, piece) for piece in pieces]


@functools.lru_cache(maxsize=256)
def _parts(obstacle: Obstacle) -> _Parts:
    fcl = _fcl()
    objects = tuple(fcl.CollisionObject(g, tf) for g, tf in fcl_pieces(obstacle))
    base = obstacle.fcl_base()
    if base is None:
        return _Parts(objects=objects)
    zb = float(base[0])
    geometry, tf = _transform(fcl, base[1])
    slab = fcl.CollisionObject(geometry, tf)
    # fcl.Halfspace(n, d) is {p : n . p <= d}; n = -e_z, d = -z_b gives {z >= z_b}
    half = fcl.CollisionObject(fcl.Halfspace(np.array([0.0, 0.0, -1.0]), -zb), fcl.Transform())
    return _Parts(objects=objects, base_slab=slab, upper_half=half, base_z=zb)


def collision_objects(obstacle: Obstacle) -> tuple[Any, ...]:
    """One ``fcl.CollisionObject`` per piece of ``fcl_geometry()`` (cached); their union is
    the solid (for a hemisphere: the full sphere, see :func:`collision_object`)."""
    return _parts(obstacle).objects


def collision_object(obstacle: Obstacle) -> Any:
    """The first ``fcl.CollisionObject`` of the obstacle (cached): the whole solid for a
    single-piece obstacle.

    For a hemisphere this is the full sphere (FCL has no half-ball); use
    :func:`fcl_signed_distance` and :func:`fcl_collides` for the exact half-ball, and
    :func:`collision_objects` for an obstacle of several pieces.
    """
    return _parts(obstacle).main


def _distance(fcl: Any, obj: Any, probe: Any) -> float:
    """Unsigned FCL distance (closed form for sphere/cylinder pairs); <= 0 when colliding."""
    request = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=False)
    return float(fcl.distance(obj, probe, request, fcl.DistanceResult()))


def _penetration(fcl: Any, obj: Any, probe: Any) -> float:
    """Penetration depth of the probe into ``obj`` (0 when they do not collide)."""
    request = fcl.CollisionRequest(enable_contact=True, num_max_contacts=1)
    result = fcl.CollisionResult()
    if fcl.collide(obj, probe, request, result) == 0 or not result.contacts:
        return 0.0
    return float(max(c.penetration_depth for c in result.contacts))


def _signed_distance_one(fcl: Any, parts: _Parts, probe: Any, point: np.ndarray) -> float:
    probe.setTranslation(point)
    if parts.base_slab is None:
        d = min(_distance(fcl, obj, probe) for obj in parts.objects)
        if d > 0.0:
            return d
        return -max(_penetration(fcl, obj, probe) for obj in parts.objects)
    # a solid cut by its base plane (Obstacle.fcl_base; a hemisphere)
    if point[2] < parts.base_z:
        return _distance(fcl, parts.base_slab, probe)
    d = _distance(fcl, parts.main, probe)
    if d > 0.0:
        return d
    return -min(_penetration(fcl, parts.main, probe), _penetration(fcl, parts.upper_half, probe))


def fcl_signed_distance(obstacle: Obstacle, points: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points (..., 3) to the obstacle's surface, from FCL queries.

    Positive outside, negative inside; shape (...). See the module docstring for the queries
    used and their measured accuracy.
    """
    fcl = _fcl()
    pts = np.asarray(points, dtype=float)
    if pts.shape[-1:] != (3,):
        raise ValueError(f"points must have shape (..., 3), got {pts.shape}")
    parts = _parts(obstacle)
    probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform())
    flat = pts.reshape(-1, 3)
    out = np.array([_signed_distance_one(fcl, parts, probe, p) for p in flat], dtype=float)
    return out.reshape(pts.shape[:-1])


def fcl_collides(obstacle: Obstacle, center: np.ndarray, radius: float) -> bool:
    """Does the ball of ``radius`` (m) centred at ``center`` (3,) intersect the obstacle?

    ``fcl.collide`` of an ``fcl.Sphere(radius)`` with each piece of the obstacle; for a
    hemisphere with the sphere when the centre is at or above the base plane, else with the
    base slab (exact half-ball test, module docstring).
    """
    fcl = _fcl()
    c = np.asarray(center, dtype=float).reshape(3)
    if not radius >= 0.0:
        raise ValueError(f"radius must be >= 0, got {radius!r}")
    parts = _parts(obstacle)
    targets = parts.objects
    if parts.base_slab is not None and c[2] < parts.base_z:
        targets = (parts.base_slab,)
    ball = fcl.CollisionObject(fcl.Sphere(float(radius)), fcl.Transform(c))
    return any(
        fcl.collide(target, ball, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
        for target in targets
    )

"""Tests of the obstacle primitives: analytic signed distance, agreement with FCL, and the
activation geometry of eqs. 12-18 (docs/paper_reading.md, eqs. 12-18, and the entries per
shape after it). Expected values are hand-worked, not copied from the code."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from swarmpc.framework.core.settings import MPCSettings
from swarmpc.obstacles.cylinder import Cylinder
from swarmpc.obstacles.hemisphere import Hemisphere
from swarmpc.obstacles.sphere import Sphere

fcl = pytest.importorskip("fcl")
from swarmpc.obstacles.fcl_geometry import (  # noqa: E402
    collision_object,
    fcl_collides,
    fcl_signed_distance,
)

INF = math.inf
TOL = 1e-6  # the analytic sdf adds sqrt(NORM_EPS2) = 1e-7 m in places
SETTINGS = MPCSettings()  # R^p = 2, d^d = 105, Delta h = 0.48, ray only, away-from-centre
#: r_s^z = r_h^z = r^z (Delta h / (0.1 Delta lambda_max))^2 = 0.1 (0.48 / 0.4)^2
Z_WEIGHT = 0.1 * 1.2**2

#: Table 6 of the paper
PAPER_OBSTACLES = [
    Cylinder(name="jungle 1", x=28.0, y=115.0, radius=44.0, height=6.0),
    Cylinder(name="jungle 2", x=148.0, y=46.0, radius=31.0, height=10.0),
    Cylinder(name="thunderstorm 1", x=337.0, y=113.0, radius=41.0, height=INF),
    Cylinder(name="thunderstorm 2", x=350.0, y=28.0, radius=23.0, height=INF),
    Cylinder(name="mountain 1", x=475.0, y=250.0, radius=48.0, height=32.0),
    Cylinder(name="mountain 2", x=615.0, y=60.0, radius=45.0, height=30.0),
    Hemisphere(name="air defence", x=565.0, y=160.0, z=0.0, radius=90.0),
    Sphere(name="early warning", x=695.0, y=305.0, z=63.0, radius=60.0),
]


def sd(obstacle, point) -> float:
    return float(obstacle.signed_distance(np.array(point, dtype=float)))


def state(x, y, z, psi_deg, v=10.0, lam=0.0) -> np.ndarray:
    """[x, y, v, psi, z, lambda]; psi from +Y towards +X (90 deg = heading +X)."""
    return np.array([x, y, v, math.radians(psi_deg), z, lam])


# --------------------------------------------------------------------------------------------
# analytic signed distance


SPHERE_CASES = [
    ((1, 2, 3), -5.0),  # centre
    ((1, 2, 8), 0.0),  # top of the surface
    ((1 - 3, 2 + 4, 3), 0.0),  # surface, |(3, 4)| = 5
    ((1 + 6, 2 + 8, 3), 5.0),  # |(6, 8)| = 10
    ((1 + 3, 2, 3), -2.0),
    ((1, 2 - 1, 3 + 1), 1.0 * math.sqrt(2) - 5.0),
]


@pytest.mark.parametrize(("point", "expected"), SPHERE_CASES)
def test_sphere_signed_distance(point, expected):
    s = Sphere(x=1.0, y=2.0, z=3.0, radius=5.0)
    assert sd(s, point) == pytest.approx(expected, abs=TOL)


# cylinder around the z axis, radius 10, 0 <= z <= 20
FINITE_CYLINDER_CASES = [
    ((13, 0, 10), 3.0),  # side
    ((3, 4, 25), 5.0),  # above the top face
    ((0, 5, -2), 2.0),  # below the bottom face
    ((10 + 3, 0, 20 + 4), 5.0),  # top corner region: sqrt(3^2 + 4^2)
    ((0, -(10 + 6), -8), 10.0),  # bottom corner region: sqrt(6^2 + 8^2)
    ((6, 8, 7), 0.0),  # on the side, rho = 10
    ((8, 0, 10), -2.0),  # inside: side 2, top 10, bottom 10
    ((0, 0, 19), -1.0),  # inside: top 1
    ((0, 0, 0.5), -0.5),  # inside: bottom 0.5
    ((3, 4, 17.5), -2.5),  # inside: side 5, top 2.5
]


@pytest.mark.parametrize(("point", "expected"), FINITE_CYLINDER_CASES)
def test_finite_cylinder_signed_distance(point, expected):
    c = Cylinder(x=0.0, y=0.0, radius=10.0, height=20.0)
    assert sd(c, point) == pytest.approx(expected, abs=TOL)


INFINITE_CYLINDER_CASES = [
    ((5 + 6, -5 + 8, 1000), 0.0),
    ((5 + 12, -5 + 16, -300), 10.0),  # |(12, 16)| - 10, height is irrelevant
    ((5, -5 + 3, 7), -7.0),
    ((5 - 9, -5, 1e4), -1.0),
]


@pytest.mark.parametrize(("point", "expected"), INFINITE_CYLINDER_CASES)
def test_infinite_cylinder_signed_distance(point, expected):
    c = Cylinder(x=5.0, y=-5.0, radius=10.0, height=INF)
    assert c.infinite
    assert sd(c, point) == pytest.approx(expected, abs=TOL)


# upper half-ball, base centre (0, 0, 10), radius 10
HEMISPHERE_CASES = [
    ((0, 0, 25), 5.0),  # above the dome
    ((9, 0, 22), 5.0),  # above the dome, |(9, 12)| = 15
    ((6, 0, 18), 0.0),  # on the dome, |(6, 8)| = 10
    ((12, 0, 10.5), math.sqrt(144.25) - 10.0),  # above the base plane, outside the rim
    ((3, 4, 7), 3.0),  # below the base plane, straight down from the disk
    ((13, 0, 6), 5.0),  # below and outside the rim: corner distance sqrt(3^2 + 4^2)
    ((0, 16, 2), 10.0),  # below and outside the rim: sqrt(6^2 + 8^2)
    ((3, 0, 11), -1.0),  # inside near the base: base 1, dome 10 - sqrt(10)
    ((0, 0, 19), -1.0),  # inside near the dome: dome 1, base 9
    ((6, 0, 17), -(10.0 - math.sqrt(85.0))),  # inside: dome 0.78, base 7
]


@pytest.mark.parametrize(("point", "expected"), HEMISPHERE_CASES)
def test_hemisphere_signed_distance(point, expected):
    h = Hemisphere(x=0.0, y=0.0, z=10.0, radius=10.0)
    assert sd(h, point) == pytest.approx(expected, abs=TOL)


def test_signed_distance_is_vectorised():
    s = Sphere(x=0.0, y=0.0, z=0.0, radius=1.0)
    pts = np.array([[[2.0, 0, 0], [0, 3.0, 0]], [[0, 0, 0.5], [0, 0, -4.0]]])
    np.testing.assert_allclose(s.signed_distance(pts), [[1.0, 2.0], [-0.5, 3.0]], atol=TOL)
    np.testing.assert_allclose(fcl_signed_distance(s, pts), [[1.0, 2.0], [-0.5, 3.0]], atol=TOL)


# --------------------------------------------------------------------------------------------
# FCL agreement


def sample_box(obstacle) -> tuple[np.ndarray, np.ndarray]:
    """A box around the obstacle, 30 % larger than its extent (z: 40 m for infinite heights)."""
    if isinstance(obstacle, Cylinder):
        r = obstacle.radius
        zt = 40.0 if obstacle.infinite else obstacle.height
        lo = np.array([obstacle.x - 1.3 * r, obstacle.y - 1.3 * r, -0.3 * zt])
        hi = np.array([obstacle.x + 1.3 * r, obstacle.y + 1.3 * r, 1.3 * zt])
        return lo, hi
    c = np.array([obstacle.x, obstacle.y, obstacle.z])
    return c - 1.3 * obstacle.radius, c + 1.3 * obstacle.radius


@pytest.mark.parametrize("obstacle", PAPER_OBSTACLES, ids=lambda o: o.name)
def test_fcl_signed_distance_agrees(obstacle):
    rng = np.random.default_rng(20230611)
    lo, hi = sample_box(obstacle)
    pts = rng.uniform(lo, hi, size=(200, 3))
    analytic = obstacle.signed_distance(pts)
    exact = fcl_signed_distance(obstacle, pts)
    assert exact.shape == (200,)
    assert (analytic < 0).any() and (analytic > 0).any()
    np.testing.assert_allclose(exact, analytic, rtol=0, atol=1e-6)


@pytest.mark.parametrize("obstacle", PAPER_OBSTACLES, ids=lambda o: o.name)
def test_fcl_collides_agrees(obstacle):
    rng = np.random.default_rng(7)
    lo, hi = sample_box(obstacle)
    centres = rng.uniform(lo, hi, size=(200, 3))
    radii = np.where(rng.random(200) < 0.5, SETTINGS.protection_radius, rng.uniform(0.1, 15, 200))
    analytic = obstacle.signed_distance(centres)
    keep = np.abs(analytic - radii) > 1e-6
    expected = analytic < radii
    got = np.array([fcl_collides(obstacle, c, r) for c, r in zip(centres, radii, strict=True)])
    assert expected[keep].any() and not expected[keep].all()
    np.testing.assert_array_equal(got[keep], expected[keep])


def test_hemisphere_ball_below_rim_does_not_collide():
    """A ball below the base plane that meets the full sphere and crosses the base plane, but
    only outside the rim, misses the half-ball (the sphere and half-space tests alone would
    both say "collides")."""
    h = Hemisphere(x=0.0, y=0.0, z=0.0, radius=10.0)
    centre = np.array([10.5, 0.0, -1.5])  # corner distance sqrt(0.25 + 2.25) = 1.58
    assert not fcl_collides(h, centre, 1.55)
    assert fcl_collides(h, centre, 1.6)
    assert fcl_collides(Sphere(x=0.0, y=0.0, z=0.0, radius=10.0), centre, 1.55)


def test_the_half_ball_is_the_declared_base_cut_not_the_class():
    """The exact half-ball comes from ``Obstacle.fcl_base`` (the base plane and the base-disk
    cylinder), not from the checks knowing the Hemisphere class: a point below the base is
    at its distance to the base disk; a kind that declares no cut (the default) is its full
    FCL sphere there."""
    h = Hemisphere(x=0.0, y=0.0, z=0.0, radius=10.0)
    below = np.array([[0.0, 0.0, -3.0], [12.0, 0.0, -4.0]])
    expected = np.array([3.0, math.hypot(2.0, 4.0)])  # to the disk centre, to the rim
    np.testing.assert_allclose(fcl_signed_distance(h, below), expected, atol=1e-7)
    assert Sphere.fcl_base(Sphere(x=0.0, y=0.0, z=0.0, radius=10.0)) is None

    class FullSphereFCL(Hemisphere):  # the same kind, declaring no cut
        def fcl_base(self):
            return None

    full = FullSphereFCL(x=0.0, y=0.0, z=0.0, radius=10.0)
    np.testing.assert_allclose(fcl_signed_distance(full, below[:1]), [-7.0], atol=1e-7)


def test_fcl_hand_values():
    c = Cylinder(x=0.0, y=0.0, radius=10.0, height=20.0)
    pts = np.array([p for p, _ in FINITE_CYLINDER_CASES if _ != 0.0], dtype=float)
    want = [e for _, e in FINITE_CYLINDER_CASES if e != 0.0]
    np.testing.assert_allclose(fcl_signed_distance(c, pts), want, atol=TOL)
    h = Hemisphere(x=0.0, y=0.0, z=10.0, radius=10.0)
    pts = np.array([p for p, e in HEMISPHERE_CASES if e != 0.0], dtype=float)
    want = [e for _, e in HEMISPHERE_CASES if e != 0.0]
    np.testing.assert_allclose(fcl_signed_distance(h, pts), want, atol=TOL)


def test_collision_object_is_cached():
    s = PAPER_OBSTACLES[-1]
    obj = collision_object(s)
    assert isinstance(obj, fcl.CollisionObject)
    assert collision_object(s) is obj
    np.testing.assert_allclose(obj.getTranslation(), [695.0, 305.0, 63.0])


def test_import_swarmpc_does_not_import_fcl():
    code = (
        "import sys, swarmpc, swarmpc.obstacles.fcl_geometry, swarmpc.obstacles.sphere; "
        "print('fcl' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------------------------
# activation geometry: sphere (eqs. 12-13)

BALL = Sphere(x=100.0, y=0.0, z=50.0, radius=20.0)


def test_sphere_straight_at_centre_same_altitude():
    # surface distance 100 - 20 = 80 <= 105; ray through the centre: d_ss = 0 < 22
    a = BALL.activation(state(0, 0, 50, 90), SETTINGS)
    assert a.within_detection and a.detected
    assert a.ray_distance == pytest.approx(0.0, abs=1e-12)
    assert a.xy_term == pytest.approx((100.0, 0.0, 20.0))  # section at the centre: R
    assert a.z_term == pytest.approx((50.48, Z_WEIGHT))  # at the centre's altitude: climb


def test_sphere_below_centre_descends_above_climbs():
    below = BALL.activation(state(0, 0, 47, 90), SETTINGS)
    # d_ss = |dz| = 3; section radius sqrt(20^2 - 3^2) = sqrt(391)
    assert below.ray_distance == pytest.approx(3.0)
    assert below.xy_term == pytest.approx((100.0, 0.0, math.sqrt(391.0)))
    assert below.z_term == pytest.approx((47.0 - 0.48, Z_WEIGHT))
    above = BALL.activation(state(0, 0, 54, 90), SETTINGS)
    assert above.xy_term == pytest.approx((100.0, 0.0, math.sqrt(400.0 - 16.0)))
    assert above.z_term == pytest.approx((54.48, Z_WEIGHT))
    up = BALL.activation(state(0, 0, 47, 90), MPCSettings(delta_h_sign="up"))
    assert up.z_term == pytest.approx((47.48, Z_WEIGHT))


def test_sphere_behind_is_off_with_ray_on_with_line():
    s = state(0, 0, 50, -90)  # heading -X, the sphere is behind
    a = BALL.activation(s, SETTINGS)
    assert a.within_detection and not a.detected
    assert a.ray_distance == pytest.approx(100.0)  # foot of the ray is the UAV itself
    line = BALL.activation(s, MPCSettings(ray_only=False))
    assert line.detected and line.ray_distance == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("offset", "on"), [(23.0, False), (21.0, True)])
def test_sphere_ray_passing_distance(offset, on):
    # level flight along +X at y = offset: d_ss = offset; threshold R + R^p = 22
    a = BALL.activation(state(0, offset, 50, 90), SETTINGS)
    assert a.within_detection  # sqrt(100^2 + 23^2) - 20 = 82.6
    assert a.ray_distance == pytest.approx(offset)
    assert a.detected is on
    if on:
        assert a.xy_term == pytest.approx((100.0, 0.0, 20.0))


def test_sphere_beyond_detection_distance():
    far = BALL.activation(state(-26, 0, 50, 90), SETTINGS)  # surface distance 126 - 20 = 106
    assert not far.within_detection and not far.detected
    near = BALL.activation(state(-24, 0, 50, 90), SETTINGS)  # 104
    assert near.within_detection and near.detected


def test_sphere_plane_misses_ball_xy_off_z_on():
    # z = 29: |dz| = 21 > R, but d_ss = 21 < 22: only the z term (descend, below the centre)
    a = BALL.activation(state(0, 0, 29, 90), SETTINGS)
    assert a.ray_distance == pytest.approx(21.0)
    assert a.xy_term is None
    assert a.z_term == pytest.approx((28.52, Z_WEIGHT))


def test_ray_distance_values():
    s = Sphere(x=50.0, y=10.0, z=0.0, radius=5.0)
    a = s.activation(state(0, 0, 0, 90), SETTINGS)
    assert a.ray_distance == pytest.approx(10.0, abs=1e-12)
    # climbing ray: velocity (3, 0, 4), direction (0.6, 0, 0.8); centre (30, 0, 0):
    # distance to the line = 30 * 0.8 = 24 (foot at t = 18 m along it, ahead)
    s = Sphere(x=30.0, y=0.0, z=0.0, radius=5.0)
    a = s.activation(state(0, 0, 0, 90, v=3.0, lam=4.0), SETTINGS)
    assert a.ray_distance == pytest.approx(24.0)


# --------------------------------------------------------------------------------------------
# activation geometry: cylinder (eqs. 14-16)


def test_cylinder_above_is_off():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=30.0)
    a = c.activation(state(0, 0, 32.5, 90), SETTINGS)  # z > h + R^p = 32
    assert a.mode == "above" and not a.detected
    # the surface is sqrt(80^2 + 2.5^2) = 80.04 m away: within d^d (field definition)
    assert a.within_detection
    just_below = c.activation(state(0, 0, 31.5, 90), SETTINGS)
    assert just_below.detected


def test_cylinder_ray_distance_eq14():
    # psi = 45 deg from (0, 0), axis at (10, 0): eq. 14 |(x - xc) cot psi - (y - yc)| /
    # (1 + cot^2 psi)^(1/2) = |-10| / sqrt(2)
    c = Cylinder(x=10.0, y=0.0, radius=1.0, height=5.0)
    a = c.activation(state(0, 0, 1, 45), SETTINGS)
    assert a.ray_distance == pytest.approx(10.0 / math.sqrt(2.0))
    assert not a.detected  # 7.07 >= R + R^p = 3


def test_infinite_cylinder_bypass():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=INF)
    a = c.activation(state(0, 5, 500, 90), SETTINGS)
    assert a.within_detection and a.mode == "bypass"
    assert a.ray_distance == pytest.approx(5.0)
    assert a.xy_term == pytest.approx((100.0, 0.0, 20.0))
    assert a.z_term is None
    off = c.activation(state(0, 22.5, 500, 90), SETTINGS)  # d_cs = 22.5 >= 22
    assert not off.detected


def test_finite_cylinder_leap():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=5.0)
    z = 6.0  # <= h + R^p = 7
    # eq. 16 with d = 100: d_t = 2*20 + 2 sqrt((5 - 6)^2 + 80^2) = 200.0125,
    # d_a = 20 pi + 2*80 = 222.83 -> leap
    d_t = 40.0 + 2.0 * math.sqrt(1.0 + 6400.0)
    d_a = 20.0 * math.pi + 160.0
    assert d_t < d_a
    a = c.activation(state(0, 0, z, 90), SETTINGS)
    assert a.within_detection and a.mode == "leap"
    assert a.xy_term is None
    # z term: target h + R^p = 7, weight r^z ((h + R^p) / z)^2 = 0.1 * (7/6)^2 = 0.13611
    assert a.z_term == pytest.approx((7.0, 0.1 * 49.0 / 36.0))


def test_tall_cylinder_bypass():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=80.0)
    # d_t = 40 + 2 sqrt(70^2 + 80^2) = 252.6 > d_a = 222.83 -> bypass
    assert 40.0 + 2.0 * math.hypot(70.0, 80.0) > 20.0 * math.pi + 160.0
    a = c.activation(state(0, 0, 10, 90), SETTINGS)
    assert a.mode == "bypass"
    assert a.xy_term == pytest.approx((100.0, 0.0, 20.0))
    assert a.z_term is None


def test_cylinder_above_footprint_leaps():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=30.0)
    s = state(95, 0, 31, 90)  # above the footprint (d = 5 < 20), z = 31 <= 32
    a = c.activation(s, SETTINGS)
    assert a.mode == "leap"
    assert a.z_term == pytest.approx((32.0, 0.1 * (32.0 / 31.0) ** 2))
    # literal eq. 16 there: d_t = 40 + 2 sqrt(1 + 15^2) = 70.07 > d_a = 20 pi - 30 = 32.8
    literal = c.activation(s, MPCSettings(leap_when_above_footprint=False))
    assert literal.mode == "bypass"


def test_cylinder_weight_altitude_floor():
    c = Cylinder(x=100.0, y=0.0, radius=20.0, height=5.0)
    a = c.activation(state(10, 0, 0.25, 90), SETTINGS)
    # d = 90: d_t = 40 + 2 sqrt(4.75^2 + 70^2) = 180.3 < d_a = 62.83 + 140 -> leap;
    # z floored at 1 m: weight 0.1 * 7^2
    assert a.mode == "leap"
    assert a.z_term == pytest.approx((7.0, 4.9))


# --------------------------------------------------------------------------------------------
# activation geometry: hemisphere (eqs. 17-18)

DOME = Hemisphere(x=100.0, y=0.0, z=0.0, radius=50.0)


def test_hemisphere_low_approach():
    # level at z = 30 towards the dome: foot (100, 0, 30), z_n = 30 >= 0, d_hs = 30 < 52;
    # surface distance sqrt(100^2 + 30^2) - 50 = 54.4
    a = DOME.activation(state(0, 0, 30, 90), SETTINGS)
    assert a.within_detection and a.detected and a.mode == "avoid"
    assert a.ray_distance == pytest.approx(30.0)
    assert a.xy_term == pytest.approx((100.0, 0.0, 40.0))  # sqrt(50^2 - 30^2)
    assert a.z_term == pytest.approx((30.48, Z_WEIGHT))


def test_hemisphere_plane_above_dome_z_only():
    a = DOME.activation(state(0, 0, 51, 90), SETTINGS)  # d_hs = 51 < 52, plane misses
    assert a.xy_term is None
    assert a.z_term == pytest.approx((51.48, Z_WEIGHT))


def test_hemisphere_base_above_path_is_off():
    h = Hemisphere(x=100.0, y=0.0, z=50.0, radius=50.0)
    # level at z = 10: z_n = 10 < 50 -> off, although d_hs = 40 < 52;
    # surface (rim) distance sqrt(50^2 + 40^2) = 64.0 <= 105
    a = h.activation(state(0, 0, 10, 90), SETTINGS)
    assert a.within_detection
    assert a.ray_distance == pytest.approx(40.0)
    assert not a.detected


def test_hemisphere_descending_past_base_is_off():
    # velocity (10, 0, -5) from (0, 0, 20); centre (100, 0, 0): t = (1000 + 100) / 125 = 8.8,
    # foot (88, 0, -24): z_n = -24 < 0 -> off; d_hs = sqrt(12^2 + 24^2) = 26.8 < 52
    a = DOME.activation(state(0, 0, 20, 90, v=10.0, lam=-5.0), SETTINGS)
    assert a.ray_distance == pytest.approx(math.sqrt(720.0))
    assert a.within_detection and not a.detected

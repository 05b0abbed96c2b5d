"""Core obstacle kinds ``box`` (turned about the vertical) and ``wall`` (with openings), the
opening rule and groups of touching obstacles.

Geometry is checked against independent computations: FCL's distances (closed form for a point
and a box) and, for walls with openings, a brute-force distance to a dense classification grid
of the solid (the definition of the solid, not the sdf's formulas). The flight test flies a
column of UAVs through the window of a thin wall with IPOPT and APCMPIO and certifies it with
``swarmpc verify``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.plugins.contracts import check_obstacle
from swarmpc.obstacles.box import Box
from swarmpc.obstacles.cylinder import Cylinder
from swarmpc.obstacles.fcl_geometry import fcl_collides, fcl_signed_distance
from swarmpc.obstacles.groups import ObstacleGroups, group_obstacles
from swarmpc.obstacles.sphere import Sphere
from swarmpc.obstacles.wall import MAX_OPENINGS, Wall

pytestmark = pytest.mark.long(seconds=25)

SETTINGS = MPCSettings()  # R^p = 2 m, d^d = 105 m
RP = SETTINGS.protection_radius


def wall(openings=(), **kw) -> Wall:
    table = {
        "kind": "wall",
        "x0_m": 80.0,
        "y0_m": -20.0,
        "x1_m": 80.0,
        "y1_m": 20.0,
        "thickness_m": 0.6,
        "z_min_m": 0.0,
        "z_max_m": 30.0,
        "openings": list(openings),
        **kw,
    }
    return Wall.from_config(table, "obstacles[3]")


WINDOW = {"start_m": 16.0, "end_m": 24.0, "z_min_m": 16.0, "z_max_m": 24.0}  # 8 m x 8 m
#: walls with openings of every sort: windows, a door, a notch at an end and at the top,
#: two openings that touch, a turned wall
WALLS = {
    "window": wall([WINDOW]),
    "door_and_windows": wall(
        [
            {"start_m": 2.0, "end_m": 6.0, "z_min_m": 0.0, "z_max_m": 8.0},
            WINDOW,
            {"start_m": 28.0, "end_m": 31.0, "z_min_m": 5.0, "z_max_m": 9.0},
        ],
        thickness_m=1.5,
    ),
    "notches_touching": wall(
        [
            {"start_m": 0.0, "end_m": 5.0, "z_min_m": 20.0, "z_max_m": 30.0},
            {"start_m": 12.0, "end_m": 18.0, "z_min_m": 4.0, "z_max_m": 10.0},
            {"start_m": 18.0, "end_m": 22.0, "z_min_m": 6.0, "z_max_m": 14.0},
            {"start_m": 34.0, "end_m": 40.0, "z_min_m": 10.0, "z_max_m": 18.0},
        ],
        z_min_m=2.0,
    ),
    "turned": wall([WINDOW], x0_m=10.0, y0_m=5.0, x1_m=38.0, y1_m=33.6, thickness_m=2.0),
}


def to_world(w: Wall, a: np.ndarray, b: np.ndarray, z: np.ndarray) -> np.ndarray:
    u = w.direction
    n = np.array([-u[1], u[0]])
    return np.stack(
        [w.x0 + a * u[0] + b * n[0], w.y0 + a * u[1] + b * n[1], np.asarray(z, float)], axis=-1
    )


def wall_solid(w: Wall, a: np.ndarray, b: np.ndarray, z: np.ndarray) -> np.ndarray:
    """The definition of the solid (wall coordinates), regularised: the closed slab without
    the open opening boxes."""
    inside = (a >= 0) & (a <= w.length) & (np.abs(b) <= w.thickness / 2)
    inside &= (z >= w.z_min) & (z <= w.z_max)
    for o in w.openings:
        inside &= ~((a > o.start) & (a < o.end) & (z > o.z_min) & (z < o.z_max))
    return inside


# --------------------------------------------------------------------------- box geometry


def box_distance_local(box: Box, pts: np.ndarray) -> np.ndarray:
    """Outside distance (0 inside) from a clip in the box's own axes (independent of sdf)."""
    yaw = math.radians(box.yaw_deg)
    ex = np.array([math.cos(yaw), -math.sin(yaw)])
    ey = np.array([math.sin(yaw), math.cos(yaw)])
    d = pts[:, :2] - [box.x, box.y]
    loc = np.column_stack([d @ ex, d @ ey, pts[:, 2]])
    lo = np.array([-box.half_width_x, -box.half_width_y, box.z_min])
    hi = np.array([box.half_width_x, box.half_width_y, box.z_max])
    return np.linalg.norm(loc - np.clip(loc, lo, hi), axis=1)


def test_yaw_90_swaps_the_half_widths():
    """Yaw measured like psi (from +Y towards +X): at 90 deg the box's y axis is world +X."""
    box = Box(x=0.0, y=0.0, half_width_x=5.0, half_width_y=1.0, z_max=10.0, yaw_deg=90.0)
    pts = np.array([[0.0, 4.5, 5.0], [4.5, 0.0, 5.0], [0.0, 7.0, 5.0], [3.0, 0.0, 5.0]])
    np.testing.assert_allclose(box.signed_distance(pts), [-0.5, 3.5, 2.0, 2.0], atol=1e-6)
    axis_aligned = Box(x=0.0, y=0.0, half_width_x=1.0, half_width_y=5.0, z_max=10.0)
    rng = np.random.default_rng(0)
    q = rng.uniform([-8, -8, -3], [8, 8, 13], size=(200, 3))
    np.testing.assert_allclose(box.signed_distance(q), axis_aligned.signed_distance(q), atol=1e-9)
    # a yaw of 30 deg turns the box's y axis from +Y 30 deg towards +X
    turned = Box(x=0.0, y=0.0, half_width_x=1.0, half_width_y=5.0, z_max=10.0, yaw_deg=30.0)
    tip = 5.0 * np.array([math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0])
    assert float(turned.signed_distance(tip + [0.0, 0.0, 5.0])) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("yaw", [0.0, 17.0, -63.0, 90.0, 145.0])
def test_turned_box_sdf_against_fcl_and_a_clip(yaw):
    box = Box(
        x=12.0, y=-7.0, half_width_x=6.0, half_width_y=2.5, z_min=3.0, z_max=14.0, yaw_deg=yaw
    )
    rng = np.random.default_rng(int(yaw) + 100)
    pts = rng.uniform([0.0, -19.0, -2.0], [24.0, 5.0, 19.0], size=(600, 3))
    sd = box.signed_distance(pts)
    assert (sd < 0).sum() > 20 and (sd > 0).sum() > 300
    np.testing.assert_allclose(fcl_signed_distance(box, pts), sd, rtol=0, atol=1e-6)
    out = sd > 0
    np.testing.assert_allclose(sd[out], box_distance_local(box, pts)[out], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- wall geometry


@pytest.mark.parametrize("name", sorted(WALLS))
def test_wall_sdf_against_fcl_outside_and_brute_force(name):
    w = WALLS[name]
    rng = np.random.default_rng(len(name))
    L, t = w.length, w.thickness / 2
    q = rng.uniform([-3.0, -3.0, w.z_min - 3.0], [L + 3.0, 3.0, w.z_max + 3.0], size=(1500, 3))
    # half of the points within 1.5 m of the solid's surface
    q[:750, 1] = rng.uniform(-t - 1.5, t + 1.5, 750)
    pts = to_world(w, q[:, 0], q[:, 1], q[:, 2])
    sd = w.signed_distance(pts)
    inside = wall_solid(w, q[:, 0], q[:, 1], q[:, 2])
    assert inside.sum() > 20
    assert np.array_equal(sd < 0, inside & (sd < 0))  # negative only inside
    assert np.all(sd[inside] <= 1e-6)
    # outside: FCL's distance to the union of the solid pieces is exact
    out = sd > 1e-6
    f = fcl_signed_distance(w, pts)
    np.testing.assert_allclose(f[out], sd[out], rtol=0, atol=1e-6)
    assert np.array_equal(f < -1e-6, sd < -1e-6)
    # inside and outside: brute force over a grid classified by the definition of the solid
    from scipy.spatial import cKDTree

    h = 0.1
    ga, gb, gz = np.meshgrid(
        np.arange(-3.5, L + 3.5 + 1e-9, h),
        np.arange(-t - 2.0, t + 2.0 + 1e-9, h),
        np.arange(w.z_min - 3.5, w.z_max + 3.5 + 1e-9, h),
        indexing="ij",
    )
    grid = np.stack([ga, gb, gz], axis=-1).reshape(-1, 3)
    solid = wall_solid(w, grid[:, 0], grid[:, 1], grid[:, 2])
    near = np.abs(q[:, 1]) <= t + 1.5
    d_solid = cKDTree(grid[solid]).query(q[near])[0]
    # a point inside is at most t deep and the grid holds a free point within h sqrt(3) of
    # its nearest surface point, so its nearest free grid point lies in the solid's box grown
    # by r: the same answers as from the whole free grid, from a tree of a fraction of its size
    r = t + h * math.sqrt(3.0)
    ga, gb, gz = grid.T
    grown = (ga >= -r) & (ga <= L + r) & (np.abs(gb) <= t + r)
    grown &= (gz >= w.z_min - r) & (gz <= w.z_max + r)
    d_free = cKDTree(grid[~solid & grown]).query(q[near])[0]
    brute = np.where(inside[near], -d_free, d_solid)
    # a grid point of the right class lies within h sqrt(3) of the true nearest point
    np.testing.assert_allclose(sd[near], brute, rtol=0, atol=h * math.sqrt(3.0) + 1e-6)


@pytest.mark.parametrize("name", sorted(WALLS))
def test_wall_sdf_is_one_lipschitz(name):
    w = WALLS[name]
    rng = np.random.default_rng(7)
    q = rng.uniform([-3.0, -3.0, w.z_min - 3.0], [w.length + 3.0, 3.0, w.z_max + 3.0], (4000, 3))
    a = to_world(w, q[:, 0], q[:, 1], q[:, 2])
    b = a + rng.normal(0.0, 0.7, size=a.shape)
    ratio = np.abs(w.signed_distance(a) - w.signed_distance(b)) / np.linalg.norm(a - b, axis=1)
    assert ratio.max() <= 1.0 + 1e-6


def test_wall_without_openings_is_a_turned_box():
    w = wall(x0_m=10.0, y0_m=5.0, x1_m=38.0, y1_m=33.6, thickness_m=2.0)
    u = w.direction
    box = Box(
        x=0.5 * (w.x0 + w.x1),
        y=0.5 * (w.y0 + w.y1),
        half_width_x=0.5 * w.length,
        half_width_y=1.0,
        z_max=30.0,
        yaw_deg=math.degrees(math.atan2(-u[1], u[0])),
    )
    pts = np.random.default_rng(1).uniform([0, 0, -5], [50, 40, 35], size=(500, 3))
    np.testing.assert_allclose(w.signed_distance(pts), box.signed_distance(pts), atol=3e-7)
    assert w.convex and not WALLS["window"].convex and Box.convex and Sphere.convex


def test_wall_pieces_for_fcl_and_figures_are_the_solid_rectangles():
    w = WALLS["window"]
    assert w.solid_rectangles() == (
        (0.0, 16.0, 0.0, 30.0),
        (16.0, 24.0, 0.0, 16.0),
        (16.0, 24.0, 24.0, 30.0),
        (24.0, 40.0, 0.0, 30.0),
    )
    assert len(w.fcl_geometry()) == 4 and len(w.drawing_pieces()) == 4
    centre = np.array([80.0, 0.0, 20.0])  # the window's centre
    assert not fcl_collides(w, centre, 3.9)
    assert fcl_collides(w, centre, 4.1)


def test_ccd_sees_the_window_and_the_wall():
    """verify's continuous check against a wall of several pieces: a segment through the
    window has no contact, one through the solid has; the wall is not convex for verify."""
    import fcl

    from swarmpc.framework.analysis import continuous_checks as cc

    w = WALLS["window"]
    through = cc.ccd_contact(fcl, w, np.array([70.0, 0.0, 20.0]), np.array([90.0, 0.0, 20.0]))
    assert through is None
    hit = cc.ccd_contact(fcl, w, np.array([70.0, 0.0, 10.0]), np.array([90.0, 0.0, 10.0]))
    assert hit == pytest.approx((79.7 - 70.0) / 20.0, abs=1e-3)
    assert not cc.is_convex(w) and cc.is_convex(Box.from_config(Box.example_config(), ""))


# --------------------------------------------------------------------------- contracts


@pytest.mark.parametrize("kind", [Box, Wall])
def test_contract_and_numba_casadi_agreement_of_the_sdf(kind):
    check_obstacle(kind)  # numpy, numba and CasADi sdf agree to 1e-9, round trip, FCL pieces


def test_full_wall_meets_the_contract_and_fills_the_parameter_row():
    w = WALLS["notches_touching"]
    assert len(w.openings) == MAX_OPENINGS
    check_obstacle(w, example_config=w.to_config())
    row = w.parameter_row()
    assert row.shape == (Wall.PARAM_WIDTH,) and Wall.PARAM_WIDTH == 8 + 4 * MAX_OPENINGS


def _problem(kinds, obstacles, rng):
    from swarmpc.framework.core.problem import MPCProblem
    from swarmpc.models.semi_decoupled import SemiDecoupledModel

    model = SemiDecoupledModel()
    s = SETTINGS
    horizon = 6
    x0 = np.array([60.0, -2.0, 10.0, np.radians(90) + rng.normal(0, 0.2), 19.0, rng.normal()])
    ref = np.column_stack(
        [
            np.linspace(62, 92, horizon + 1),
            rng.normal(0, 3, horizon + 1),
            np.full(horizon + 1, 20.0),
            np.full(horizon + 1, np.radians(90)),
        ]
    )
    return MPCProblem(
        model=model,
        dt=0.5,
        x0=x0,
        ref=ref,
        horizon=horizon,
        control_horizon=3,
        free=(0, 1, 2),
        ufix=np.tile(model.hold_control(x0), (3, 1)),
        weights=np.array([*s.q_xy, s.q_z, *s.q_xy_terminal, s.q_z_terminal, *s.r_xy, s.r_z]),
        term_params=np.array(
            [s.r_obs_xy, s.protection_radius, s.barrier_epsilon, s.r_uav_xy, s.r_uav_z]
        ),
        kind_table=kinds,
        clearance_kinds=[kinds.index(type(o)) for o in obstacles],
        clearance_params=np.array([o.parameter_row() for o in obstacles]),
        clearance_flags=np.array([[1.0, 2.0]] * len(obstacles)),
    )


def test_numba_and_casadi_agree_on_box_and_wall_clearance_rows():
    """The kernel's clearance rows for boxes and walls (next to a built-in kind): the
    compiled problem and the CasADi expression agree to 1e-9 (as tests/test_problem.py does
    for the built-in kinds)."""
    casadi = pytest.importorskip("casadi")
    from swarmpc.framework.core.problem import symbolic_problem

    kinds = (Box, Cylinder, Wall)
    obstacles = (
        WALLS["window"],
        WALLS["door_and_windows"],
        Box(x=75.0, y=6.0, half_width_x=3.0, half_width_y=1.5, z_max=25.0, yaw_deg=35.0),
        Cylinder(x=70.0, y=-8.0, radius=2.0, height=40.0),
    )
    rng = np.random.default_rng(11)
    p = _problem(kinds, obstacles, rng)
    sym = symbolic_problem(p)
    F = casadi.Function("F", [sym.x, sym.p], [sym.f, sym.g])
    for _ in range(5):
        U = p.decode(rng.uniform(size=p.n_free))
        ev = p.evaluate(U)
        f, g = F(p.free_part(U), p.parameter_vector())
        assert abs(ev.cost - float(f)) <= 1e-9 * max(1.0, abs(ev.cost))
        np.testing.assert_allclose(ev.rows, np.array(g).ravel(), rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- configuration

BOX_TABLE = {
    "kind": "box",
    "x_m": 10.0,
    "y_m": 20.0,
    "half_width_x_m": 3.0,
    "half_width_y_m": 2.0,
    "z_max_m": 5.0,
}


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"half_width_x_m": -3.0}, "half_width_x_m", "must be > 0, got -3.0"),
        ({"half_width_y_m": 0.0}, "half_width_y_m", "must be > 0, got 0.0"),
        ({"z_min_m": 6.0}, "z_max_m", "must be > z_min_m = 6.0"),
        ({"z_min_m": -1.0}, "z_min_m", "must be >= 0"),
        ({"yaw_deg": math.nan}, "yaw_deg", "must be a finite number"),
        ({"yaw_deg": "north"}, "yaw_deg", "must be a finite number, got 'north' (a string)"),
        ({"height_m": 5.0}, "height_m", "unknown key"),
        ({"yaw": 5.0}, "yaw", "did you mean 'yaw_deg'?"),
    ],
)
def test_bad_box_config_names_the_key(change, key, message):
    with pytest.raises(ConfigurationError) as err:
        Box.from_config({**BOX_TABLE, **change}, "obstacles[3]")
    assert err.value.path == f"obstacles[3].{key}"
    assert message in str(err.value)


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"thickness_m": 0.0}, "thickness_m", "must be > 0"),
        ({"x1_m": 80.0, "y1_m": -20.0}, "x1_m", "must differ from (x0_m, y0_m)"),
        ({"z_max_m": -1.0}, "z_max_m", "must be > z_min_m = 0.0"),
        ({"openings": {"start_m": 1.0}}, "openings", "must be an array of tables"),
        ({"openings": [WINDOW] * 5}, "openings", "at most 4 openings per wall, got 5"),
        ({"openings": [WINDOW, 3.0]}, "openings[1]", "must be a table"),
        ({"openings": [{**WINDOW, "width_m": 2.0}]}, "openings[0].width_m", "unknown key"),
        ({"openings": [{**WINDOW, "start_m": -1.0}]}, "openings[0].start_m", "must be in [0, 40)"),
        ({"openings": [WINDOW, {**WINDOW, "end_m": 41.0}]}, "openings[1].end_m", "40]"),
        ({"openings": [{**WINDOW, "end_m": 16.0}]}, "openings[0].end_m", "(start_m = 16, 40]"),
        ({"openings": [{**WINDOW, "z_max_m": 31.0}]}, "openings[0].z_max_m", "(z_min_m = 16, 30]"),
        ({"openings": [{**WINDOW, "z_min_m": -2.0}]}, "openings[0].z_min_m", "[0, 30)"),
        (
            {"openings": [{**WINDOW, "start_m": 30.0, "end_m": 35.0}, WINDOW, {**WINDOW}]},
            "openings[1].end_m",
            "must be <= openings[2].start_m = 16 (openings must not overlap",
        ),
        (
            {"openings": [{"start_m": 0.0, "end_m": 40.0, "z_min_m": 0.0, "z_max_m": 30.0}]},
            "openings",
            "leave nothing of the wall",
        ),
    ],
)
def test_bad_wall_config_names_the_key(change, key, message):
    table = {**WALLS["window"].to_config(), **change}
    with pytest.raises(ConfigurationError) as err:
        Wall.from_config(table, "obstacles[3]")
    assert err.value.path == f"obstacles[3].{key}"
    assert message in str(err.value)


def test_round_trip_through_a_scenario_file():
    import tomllib

    from swarmpc.framework.io.scenario import dump_scenario, load_scenario, scenario_from_dict

    raw = tomllib.loads(dump_scenario(load_scenario(None)))
    raw["obstacles"] = [
        {**WALLS["door_and_windows"].to_config(), "name": "w"},
        {**BOX_TABLE, "name": "b", "yaw_deg": 30.0},
    ]
    sc = scenario_from_dict(raw)
    assert sc.obstacles[0] == Wall.from_config(raw["obstacles"][0], "obstacles[0]")
    assert sc.obstacles[1].yaw_deg == 30.0
    back = scenario_from_dict(tomllib.loads(dump_scenario(sc)))
    assert back.obstacles == sc.obstacles


# --------------------------------------------------------------------------- the opening rule


def state(x, y, z, psi_deg=90.0, v=10.0, lam=0.0):
    return np.array([x, y, v, math.radians(psi_deg), z, lam])


def test_ray_through_an_admitting_opening_is_opening_mode():
    w = WALLS["window"]  # window: y in [-4, 4], z in [16, 24] on the plane x = 80
    act = w.activation(state(40.0, 1.0, 20.0), SETTINGS)
    assert act.mode == "opening" and act.xy_term is None and act.z_term is None
    # at the frame's edge but inside the opening: still the opening (hard rows centre it)
    assert w.activation(state(40.0, 3.8, 17.0), SETTINGS).mode == "opening"
    # inside the opening but outside the band it admits: a z term to the mid-height
    low = w.activation(state(40.0, 0.0, 17.0), SETTINGS)
    assert low.mode == "opening" and low.z_term[0] == pytest.approx(20.0)
    # climbing into the window from below: the 3-D ray's altitude at the wall counts
    climb = w.activation(state(40.0, 0.0, 12.0, lam=2.0), SETTINGS)  # z = 20 at the wall
    assert climb.mode == "opening"


def test_ray_at_the_solid_part_leaps_or_bypasses_the_whole_wall():
    w = WALLS["window"]
    low_wall = wall([WINDOW], z_max_m=26.0)
    beside = w.activation(state(40.0, 8.0, 20.0), SETTINGS)  # ray 4 m beside the window
    assert beside.mode in ("leap", "bypass") and beside.detected
    below = w.activation(state(40.0, 0.0, 12.0), SETTINGS)  # ray below the window
    assert below.mode in ("leap", "bypass")
    # eq. 16 for a slab: 4 m below a 26 m top -> leap to 26 + R^p
    act = low_wall.activation(state(60.0, 12.0, 22.0), SETTINGS)
    assert act.mode == "leap" and act.z_term[0] == pytest.approx(26.0 + RP)
    # 28 m below the top, 4 m from the end: bypass round the nearer end (y = 20)
    act = w.activation(state(60.0, 16.0, 2.0), SETTINGS)
    assert act.mode == "bypass"
    cx, cy, r = act.xy_term
    assert cx == pytest.approx(80.0)
    # the circle covers the wall from the near end to R^p beyond the crossing
    assert cy + math.sqrt(r * r - 0.3**2) == pytest.approx(20.0)
    assert cy - r < 16.0 - RP + 1e-9 and cy < 16.0  # centre beyond the crossing: pushes to +Y


def test_too_small_an_opening_does_not_admit():
    slot = wall([{"start_m": 18.0, "end_m": 22.0, "z_min_m": 10.0, "z_max_m": 28.0}])  # 4 m
    assert not slot.openings[0].admits(RP)  # needs 2 R^p + 2 * 0.5 = 5 m
    assert slot.activation(state(40.0, 0.0, 20.0), SETTINGS).mode in ("leap", "bypass")


def test_off_modes():
    w = WALLS["window"]
    assert w.activation(state(85.0, 0.0, 20.0), SETTINGS).mode == "off"  # past the wall
    assert w.activation(state(79.0, 30.0, 20.0, psi_deg=0.0), SETTINGS).mode == "off"  # along
    assert w.activation(state(40.0, 0.0, 30.0 + RP + 0.1), SETTINGS).mode == "above"
    far = w.activation(state(-40.0, 0.0, 10.0), SETTINGS)
    assert not far.within_detection and not far.detected
    assert w.activation(state(40.0, 30.0, 10.0), SETTINGS).mode == "off"  # ray beyond the end


def test_box_avoidance_is_the_papers_on_the_circumscribed_circle():
    box = Box(x=0.0, y=0.0, half_width_x=10.0, half_width_y=6.0, z_max=80.0, yaw_deg=40.0)
    act = box.activation(state(-30.0, 3.0, 20.0), SETTINGS)
    assert act.mode == "bypass" and act.xy_term == pytest.approx((0.0, 0.0, math.hypot(10, 6)))
    flat = Box(x=0.0, y=0.0, half_width_x=20.0, half_width_y=18.0, z_max=14.0, yaw_deg=10.0)
    act = flat.activation(state(-40.0, 0.0, 10.0), SETTINGS)
    assert act.mode == "leap" and act.z_term[0] == pytest.approx(14.0 + RP)
    assert flat.activation(state(-40.0, 0.0, 14.0 + RP + 0.5), SETTINGS).mode == "above"


# --------------------------------------------------------------------------- groups


def window_of_boxes() -> list[Box]:
    """A wall across x = 80 built from four boxes round an 8 m x 8 m hole (y, z in 16..24 of
    a 40 m x 30 m wall), plus a sphere far away."""
    common = {"x": 80.0, "half_width_x": 0.3}
    return [
        Box(name="left", y=-12.0, half_width_y=8.0, z_max=30.0, **common),
        Box(name="right", y=12.0, half_width_y=8.0, z_max=30.0, **common),
        Box(name="sill", y=0.0, half_width_y=4.0, z_max=16.0, **common),
        Box(name="lintel", y=0.0, half_width_y=4.0, z_min=24.0, z_max=30.0, **common),
    ]


def test_touching_boxes_form_one_group_isolated_obstacles_their_own():
    boxes = window_of_boxes()
    ball = Sphere(name="ball", x=0.0, y=200.0, z=20.0, radius=10.0)
    near = Box(name="near", x=80.0, y=23.0, half_width_x=1.0, half_width_y=1.0, z_max=5.0)
    far = Box(name="far", x=80.0, y=30.0, half_width_x=1.0, half_width_y=1.0, z_max=5.0)
    groups = group_obstacles([*boxes, ball, near, far], RP)
    # "near" is 2 m (< 2 R^p) from the right box, "far" 9 m
    assert groups == ((0, 1, 2, 3, 5), (4,), (6,))


def test_group_ray_through_the_hole_passes_and_at_a_box_decides_once():
    boxes = window_of_boxes()
    ball = Sphere(name="ball", x=0.0, y=200.0, z=20.0, radius=10.0)
    groups = ObstacleGroups([*boxes, ball], RP)
    # through the middle of the hole no member switches a term on: that stands
    acts = groups.activations_at(state(40.0, 0.5, 20.0), 0.0, SETTINGS)
    assert not any(a.detected for a in acts)
    # off-centre through the hole, 1 m from its side: the paper's per-box rule would lift the
    # UAV towards the right box's top (into the lintel); the group finds room in the hole
    own = boxes[1].activation(state(40.0, 3.0, 20.0), SETTINGS)
    assert own.mode == "leap" and own.z_term[0] == pytest.approx(30.0 + RP)
    acts = groups.activations_at(state(40.0, 3.0, 20.0), 0.0, SETTINGS)
    assert [a.mode for a in acts[:4]] == ["opening"] * 4 and not any(a.detected for a in acts)
    # at the left box: one joint term, carried by one member, the others report "group"
    acts = groups.activations_at(state(40.0, -10.0, 10.0), 0.0, SETTINGS)
    modes = [a.mode for a in acts[:4]]
    assert sum(a.detected for a in acts[:4]) == 1 and modes.count("group") == 3
    joint = next(a for a in acts[:4] if a.detected)
    assert joint.mode in ("leap", "bypass")
    if joint.mode == "leap":
        assert joint.z_term[0] == pytest.approx(30.0 + RP)  # over the highest top
    # the isolated sphere keeps exactly its own activation
    s = state(-40.0, 200.0, 20.0)
    assert groups.activations_at(s, 0.0, SETTINGS)[4] == ball.activation_at(s, 0.0, SETTINGS)


def test_group_leaps_over_the_highest_member_not_into_it():
    """A 10 m block against a 40 m tower: the block alone would lift the UAV towards 12 m,
    into the tower; the group leaps over 40 + R^p or bypasses the pair."""
    block = Box(name="block", x=60.0, y=0.0, half_width_x=10.0, half_width_y=10.0, z_max=10.0)
    tower = Box(name="tower", x=75.0, y=0.0, half_width_x=5.0, half_width_y=10.0, z_max=40.0)
    assert block.activation(state(20.0, 0.0, 8.0), SETTINGS).mode == "leap"
    acts = ObstacleGroups([block, tower], RP).activations_at(state(20.0, 0.0, 8.0), 0.0, SETTINGS)
    joint = [a for a in acts if a.detected]
    assert len(joint) == 1
    if joint[0].mode == "leap":
        assert joint[0].z_term[0] == pytest.approx(40.0 + RP)
    else:
        assert joint[0].mode == "bypass" and joint[0].xy_term[2] >= 10.0


# --------------------------------------------------------------------------- flight

SEMI_DECOUPLED = {
    "kind": "semi_decoupled",
    "beta_v_s": 1.0,
    "beta_psi_s": 0.75,
    "beta_z_s": 1.0,
    "beta_lambda_s": 0.3,
    "v_min_mps": 5.0,
    "v_max_mps": 15.0,
    "psi_min_deg": 0.0,
    "psi_max_deg": 360.0,
    "lambda_min_mps": -5.0,
    "lambda_max_mps": 5.0,
    "dv_max_mps2": 4.0,
    "dpsi_max_degps": 10.0,
    "dlambda_max_mps2": 4.0,
    "enforce_yaw_bounds": False,
}
N_UAV = 3
SPACING = 8.0  # m between the UAVs of the column (2 R^p = 4 m)
DURATION = 12.0
WALL_X = 80.0
WINDOW_WALL = {
    "kind": "wall",
    "name": "window wall",
    "x0_m": WALL_X,
    "y0_m": -40.0,
    "x1_m": WALL_X,
    "y1_m": 40.0,
    "thickness_m": 0.6,
    "z_min_m": 0.0,
    "z_max_m": 40.0,
    "openings": [{"start_m": 36.0, "end_m": 44.0, "z_min_m": 16.0, "z_max_m": 24.0}],
}


def window_scenario(solver: str) -> dict:
    """Three UAVs in a column heading +X at 10 m/s and z = 20 m for a 40 m tall wall at
    x = 80 m with an 8 m x 8 m window centred on their path."""
    return {
        "scenario": {
            "name": "window",
            "description": "a column of UAVs through the window of a thin wall",
            "duration_s": DURATION,
            "dt_s": 0.5,
            "seed": 0,
        },
        "model": SEMI_DECOUPLED,
        "leader": {
            "x_m": 0.0,
            "y_m": 0.0,
            "z_m": 20.0,
            "v_mps": 10.0,
            "psi_deg": 90.0,
            "lambda_mps": 0.0,
            "segments": [
                {
                    "t_start_s": 0.0,
                    "t_end_s": DURATION,
                    "v_mps": 10.0,
                    "yaw_rate_degps": 0.0,
                    "climb_rate_mps": 0.0,
                }
            ],
        },
        "uavs": [
            {
                "name": f"UAV{i + 1}",
                "x_m": -SPACING * i,
                "y_m": 0.0,
                "z_m": 20.0,
                "v_mps": 10.0,
                "psi_deg": 90.0,
                "lambda_mps": 0.0,
            }
            for i in range(N_UAV)
        ],
        "formation": [
            {
                "t_start_s": 0.0,
                "t_end_s": DURATION,
                "shape": "column",
                "offsets_m": [[0.0, -SPACING * i, 0.0] for i in range(N_UAV)],
            }
        ],
        "obstacles": [WINDOW_WALL],
        "solver": {"name": solver},
    }


@pytest.fixture(scope="module", params=["ipopt", "apcmpio"])
def window_flight(request, tmp_path_factory):
    from swarmpc.framework.analysis.figures import draw_figures
    from swarmpc.framework.analysis.results import write_results
    from swarmpc.framework.analysis.verify import verify_result
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import scenario_from_dict

    sc = scenario_from_dict(window_scenario(request.param))
    run = simulate(sc, solver_name=request.param)
    out = write_results(run, tmp_path_factory.mktemp(f"window_{request.param}"))
    draw_figures(out)
    return sc, run, out, verify_result(out)


def test_column_flies_through_the_window(window_flight):
    sc, run, _, cert = window_flight
    X = np.asarray(run.states)
    pos = X[..., [0, 1, 4]]
    w = sc.obstacles[0]
    assert np.all(pos[-1, :, 0] > WALL_X + 10.0)  # every UAV is through
    # no sample inside the wall, none inside its protection zone
    sd = fcl_signed_distance(w, pos)
    assert sd.min() >= RP - 1e-6
    for i in range(N_UAV):
        k = int(np.argmax(pos[:, i, 0] > WALL_X))
        a, b = pos[k - 1, i], pos[k, i]
        s = (WALL_X - a[0]) / (b[0] - a[0])
        y, z = a[1:] + s * (b[1:] - a[1:])  # where the step crosses the wall's plane
        assert -4.0 + RP <= y <= 4.0 - RP and 16.0 + RP <= z <= 24.0 - RP
        # on the way in, the wall's terms were "pass the opening": no leap, no bypass
        modes = {w.activation(X[j, i], sc.mpc).mode for j in range(k)}
        assert "opening" in modes and not modes & {"leap", "bypass"}
    checks = {c.name: c for c in cert.checks}
    for name in ("clearance_sampled", "protection_zone", "clearance_continuous"):
        assert checks[name].passed, checks[name].summary
    # every step's plan held every hard row: the solver's own ("ok"), or recovered by the
    # fallback chain (with the 9 s safety horizon one IPOPT solve of this flight stops at
    # max_iter and the shifted plan holds)
    statuses = set(np.asarray(run.status).ravel())
    assert all(s == "ok" or s.startswith("recovered:") for s in statuses), statuses
    assert not any(np.asarray(run.safety, dtype=object).ravel()), "safety layer used"


def test_figures_draw_the_wall_with_its_window(window_flight):
    from swarmpc.framework.analysis.figures import load_result

    _, _, out, _ = window_flight
    spec = load_result(out).scenario.obstacles[0]
    assert spec.kind == "wall" and len(spec.pieces) == 4  # two columns, sill and lintel
    assert spec.height == 40.0 and spec.radius == pytest.approx(math.hypot(40.0, 0.3))
    for stem in ("top_view", "section_view", "view_3d"):
        assert (out / "figures" / f"{stem}.png").stat().st_size > 10_000


def test_reference_through_the_window_makes_the_wall_an_opening():
    """A UAV merging into a column heads for the solid part of a wall (the wall alone would
    leap or bypass it), while its formation slot passes the 8 m window: the reference rule
    switches the wall to "opening" (no terms); a slot through the solid part, one that never
    reaches the wall, or a lone box keep their own decisions."""
    w = WALLS["window"]  # window: y in [-4, 4], z in [16, 24] on the plane x = 80
    s = state(40.0, 10.0, 20.0)
    own = w.activation(s, SETTINGS)
    assert own.mode in ("leap", "bypass")
    groups = ObstacleGroups([w], RP)
    through = np.array(
        [[40.0, 10.0, 20.0], [60.0, 4.0, 20.0], [75.0, 0.0, 20.0], [110.0, 0.0, 20.0]]
    )
    (act,) = groups.activations_at(s, 0.0, SETTINGS, through)
    assert act.mode == "opening" and act.xy_term is None and act.z_term is None
    # close to the frame's edge (1.5 m from it): less than R^p + the opening margin
    edge = through.copy()
    edge[2:, 1] = 4.0 - 1.5
    assert groups.activations_at(s, 0.0, SETTINGS, edge)[0] == own
    solid = np.array([[40.0, 10.0, 20.0], [110.0, 10.0, 20.0]])
    assert groups.activations_at(s, 0.0, SETTINGS, solid)[0] == own
    short = np.array([[40.0, 10.0, 20.0], [45.0, 9.0, 20.0]])
    assert groups.activations_at(s, 0.0, SETTINGS, short)[0] == own
    assert groups.activations_at(s, 0.0, SETTINGS)[0] == own
    block = Box(name="block", x=80.0, y=10.0, half_width_x=5.0, half_width_y=5.0, z_max=30.0)
    alone = block.activation(s, SETTINGS)
    assert alone.mode in ("leap", "bypass")
    around = np.array([[40.0, 10.0, 20.0], [70.0, 30.0, 20.0], [110.0, 30.0, 20.0]])
    assert ObstacleGroups([block], RP).activations_at(s, 0.0, SETTINGS, around)[0] == alone

"""The third-party box obstacle of ``examples/box_obstacle``, installed the way a user would.

The plugin directory is copied to a temporary directory (so the build leaves nothing in the
source tree) and installed with ``python -m pip install --no-deps --target <tmp>/site``. pip
builds it without an isolated build environment (``--no-build-isolation``) when this
interpreter can build a wheel by itself (``setuptools >= 70.1``, or setuptools with the
``wheel`` package); otherwise pip's default isolated build fetches ``setuptools`` from the
configured package index (this venv has setuptools 65.5 without ``wheel``).

Everything that needs the entry point runs in a fresh interpreter with ``PYTHONPATH=<site>``
prepended, so that the registry of this test process is not changed. The geometry checks
import the installed module from the site directory in this process.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from plugin_install import env_with, imported_from, install

from swarmpc.framework.errors import ConfigurationError
from swarmpc.framework.settings import MPCSettings

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("pip") is None,
    reason="pip is not available in this interpreter: the plugin cannot be installed",
)

PLUGIN_DIR = Path(__file__).resolve().parents[1] / "examples" / "box_obstacle"
SETTINGS = MPCSettings()  # R^p = 2 m, d^d = 105 m, Delta h = 0.48 m
RP = SETTINGS.protection_radius
#: a feasible plan's summed constraint violation is at most the shared feasibility tolerance
#: (1e-6), so its clearance is at least R^p - 1e-6 (APCMPIO's plan over the block: 2 - 8.8e-7)
CLEARANCE_TOL = SETTINGS.feasibility_tolerance + 1e-9

#: the two MPC instances of the subprocess (one controller step, two UAVs 300 m apart):
#: UAV A flies at z = 20 m towards a 60 m tower ("bypass") with a cylinder on its other side;
#: UAV B flies 0.5 m above the protection envelope of an 18 m block's roof ("above": no
#: avoidance term) while its reference lies 4 m lower, inside the block: only the hard
#: clearance row keeps it out.
TOWER = {
    "kind": "box",
    "name": "tower",
    "x_m": 22.0,
    "y_m": 14.0,
    "half_width_x_m": 10.0,
    "half_width_y_m": 10.0,
    "z_min_m": 0.0,
    "z_max_m": 60.0,
}
BLOCK = {
    "kind": "box",
    "name": "block",
    "x_m": 325.0,
    "y_m": 0.0,
    "half_width_x_m": 20.0,
    "half_width_y_m": 10.0,
    "z_min_m": 0.0,
    "z_max_m": 18.0,
}
CYLINDER = {
    "kind": "cylinder",
    "name": "mast",
    "x_m": 25.0,
    "y_m": -16.0,
    "radius_m": 6.0,
    "height_m": 40.0,
}
#: [x, y, v, psi, z, lambda] (m, m, m/s, rad, m, m/s) at k = 0; psi = 90 deg heads +X
UAVS = [[0.0, 0.0, 10.0, math.pi / 2, 20.0, 0.0], [300.0, 0.0, 10.0, math.pi / 2, 20.5, 0.0]]
#: reference of each UAV: x = x0 + 5 + 10 t, constant y and z (m), t = 0.5 s steps
REF_YZ = [(6.0, 20.0), (0.0, 16.0)]

RUN_MPC = textwrap.dedent(
    """
    import inspect, json, math, sys
    import numpy as np
    from swarmpc.framework import registry
    from swarmpc.framework.contracts import check_obstacle
    from swarmpc.framework.controller import SwarmController
    from swarmpc.framework.settings import MPCSettings
    from swarmpc.framework.simulator import make_solver
    from swarmpc.models.semi_decoupled import SemiDecoupledModel
    from swarmpc.obstacles.fcl_geometry import fcl_signed_distance

    cfg = json.loads(sys.argv[1])
    out = {"names": registry.obstacles.names()}
    entry = next(e for e in registry.obstacles.entries() if e.name == "box")
    out["origin"], out["target"] = entry.origin, entry.target
    Box = registry.obstacles.get("box")
    out["file"] = inspect.getfile(Box)
    try:
        check_obstacle(Box)
        out["contract"] = "ok"
    except Exception as exc:
        out["contract"] = f"{type(exc).__name__}: {exc}"
    obstacles = [
        registry.obstacles.get(t["kind"]).from_config(t, f"obstacles[{i}]")
        for i, t in enumerate(cfg["obstacles"])
    ]
    settings = MPCSettings(decoupling="coupled")  # one problem per UAV: costs comparable
    states = np.array(cfg["uavs"])
    H = max(settings.horizon_long, settings.horizon_short)
    t = 0.5 * np.arange(H + 1)
    ref = np.zeros((len(states), H + 1, 4))
    for i, (y, z) in enumerate(cfg["ref_yz"]):
        ref[i] = np.column_stack(
            [states[i, 0] + 5 + 10 * t, np.full(H + 1, y), np.full(H + 1, z),
             np.full(H + 1, states[i, 3])]
        )
    out["runs"], params = {}, {}
    for name, options in (("apcmpio", {}), ("ipopt", {"max_wall_time": 30.0})):
        problems = []
        ctrl = SwarmController(
            model=SemiDecoupledModel(), obstacles=obstacles, settings=settings,
            solver=make_solver(name, options), dt=0.5, seed=0,
            problem_hook=lambda p, meta: problems.append((meta["uav"], meta["part"], p)),
        )
        records = ctrl.step(0, states, ref, states[0])
        params[name] = [p.parameter_vector() for *_, p in sorted(problems, key=lambda r: r[:2])]
        runs = []
        for i, rec in enumerate(records):
            pos = rec.trajectory[:, [0, 1, 4]]
            runs.append({
                "feasible": bool(rec.feasible), "status": rec.status, "cost": rec.cost,
                "active": rec.active, "horizon": rec.horizon, "positions": pos.tolist(),
                "fcl_clearance": {o.name: float(fcl_signed_distance(o, pos).min())
                                  for o in obstacles},
                "ref_clearance": {
                    o.name: float(o.signed_distance(ref[i, : rec.horizon + 1, :3]).min())
                    for o in obstacles
                },
            })
        out["runs"][name] = runs
        out["kind_table"] = [k.kind for k in problems[0][2].kind_table]
    out["same_instances"] = all(
        np.array_equal(a, b) for a, b in zip(params["apcmpio"], params["ipopt"], strict=True)
    )
    print(json.dumps(out))
    """
)


# --- installation ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The plugin installed with pip into a fresh target directory."""
    return install(PLUGIN_DIR, tmp_path_factory.mktemp("box_plugin"))


@pytest.fixture(scope="module")
def box_module(site):
    """``swarmpc_box`` imported from the installed copy (the site is on sys.path meanwhile)."""
    with imported_from(site, "swarmpc_box") as module:
        yield module


@pytest.fixture(scope="module")
def mpc_run(site, tmp_path_factory) -> dict:
    """The JSON printed by :data:`RUN_MPC` in a fresh interpreter that sees the plugin."""
    cfg = {"obstacles": [TOWER, BLOCK, CYLINDER], "uavs": UAVS, "ref_yz": REF_YZ}
    proc = subprocess.run(
        [sys.executable, "-c", RUN_MPC, json.dumps(cfg)],
        capture_output=True,
        text=True,
        env=env_with(site),
        cwd=tmp_path_factory.mktemp("run"),
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def box_distance(points: np.ndarray, table: dict) -> np.ndarray:
    """Distance (m) from points (..., 3) to the box of a scenario table, 0 inside: the norm
    of the point minus its nearest point of the box (independent of the plugin's sdf)."""
    c = np.array([table["x_m"], table["y_m"], 0.5 * (table["z_min_m"] + table["z_max_m"])])
    h = np.array(
        [
            table["half_width_x_m"],
            table["half_width_y_m"],
            0.5 * (table["z_max_m"] - table["z_min_m"]),
        ]
    )
    p = np.asarray(points, float)
    return np.linalg.norm(p - np.clip(p, c - h, c + h), axis=-1)


# --- discovery, contract and the MPC step (subprocess) ---------------------------------------


def test_box_is_discovered_through_the_entry_point_and_meets_the_contract(mpc_run, site):
    assert "box" in mpc_run["names"]
    assert mpc_run["origin"] == "entry point (swarmpc-box-obstacle 0.1.0)"
    assert mpc_run["target"] == "swarmpc_box:Box"
    assert Path(mpc_run["file"]).is_relative_to(site)  # the installed copy, not the sources
    assert mpc_run["contract"] == "ok"
    # a third-party kind next to a built-in one in the dispatch table of the kernel
    assert mpc_run["kind_table"] == ["box", "cylinder"]


@pytest.mark.parametrize("solver", ["apcmpio", "ipopt"])
def test_plans_next_to_a_box_are_feasible_and_keep_the_clearance(mpc_run, solver):
    """Both UAVs' references come within R^p of a box (the block's lies inside it), yet every
    predicted position keeps R^p from both boxes, by FCL and by the test's own distance."""
    tower, block = mpc_run["runs"][solver]
    assert tower["active"] == [["tower", "bypass"]]
    assert block["active"] == []  # above the roof's envelope: only the clearance row acts
    for run, table in ((tower, TOWER), (block, BLOCK)):
        assert run["ref_clearance"][table["name"]] < RP  # the reference alone would intrude
        assert run["feasible"] and run["status"] == "ok"
        pos = np.array(run["positions"])
        assert pos.shape == (run["horizon"] + 1, 3)
        assert run["fcl_clearance"][table["name"]] >= RP - CLEARANCE_TOL
        assert box_distance(pos, table).min() >= RP - CLEARANCE_TOL
        assert run["fcl_clearance"]["mast"] >= RP - CLEARANCE_TOL
    # the block's roof row is active: the plan rides on z_max + R^p over the roof
    over_roof = box_distance(np.array(block["positions"]), BLOCK)
    assert over_roof.min() < RP + 0.1


def test_ipopt_is_at_least_as_good_as_apcmpio_on_the_same_instances(mpc_run):
    """Both controllers assembled identical problems; IPOPT solves that NLP to a KKT point
    (tol 1e-8) from the hold plan, APCMPIO is a population heuristic with a fixed budget, so
    IPOPT's cost is not above APCMPIO's by more than 2 % (room for another local minimum of
    the nonconvex problem). Measured: 115.29 vs 116.10 (tower), 20.82 vs 25.24 (block)."""
    assert mpc_run["same_instances"]
    for apc, ipo in zip(mpc_run["runs"]["apcmpio"], mpc_run["runs"]["ipopt"], strict=True):
        assert math.isfinite(apc["cost"]) and math.isfinite(ipo["cost"])
        assert ipo["cost"] <= 1.02 * apc["cost"]


def test_city_scenario_checks_only_with_the_plugin_installed(site):
    city = str(PLUGIN_DIR / "city.toml")
    cmd = [sys.executable, "-m", "swarmpc", "check", city]
    ok = subprocess.run(cmd, capture_output=True, text=True, env=env_with(site), check=False)
    assert ok.returncode == 0, ok.stderr
    assert "obstacles  3 (3 box)" in ok.stdout
    try:
        importlib.metadata.distribution("swarmpc-box-obstacle")
    except importlib.metadata.PackageNotFoundError:
        bare = subprocess.run(cmd, capture_output=True, text=True, env=env_with(None), check=False)
        assert bare.returncode == 2
        assert "obstacles[0].kind: unknown obstacle kind 'box'" in bare.stderr


# --- geometry, configuration and activation (this process) ----------------------------------

#: box centred at (10, 20, 3) with half-extents (3, 2, 2): 6 x 4 m, z from 1 to 5 m
SMALL = {
    "x_m": 10.0,
    "y_m": 20.0,
    "half_width_x_m": 3.0,
    "half_width_y_m": 2.0,
    "z_min_m": 1.0,
    "z_max_m": 5.0,
}

SDF_CASES = [
    ((10.0, 20.0, 3.0), -2.0),  # centre: 2 m to the nearest faces (y and z)
    ((12.5, 20.0, 3.0), -0.5),  # inside, 0.5 m from the +x face
    ((10.0, 20.0, 4.6), -0.4),  # inside, 0.4 m below the roof
    ((13.0, 20.0, 3.0), 0.0),  # on the +x face
    ((13.0, 22.0, 5.0), 0.0),  # on a corner
    ((15.0, 20.0, 3.0), 2.0),  # 2 m in front of the +x face
    ((10.0, 20.0, 7.5), 2.5),  # above the roof
    ((10.0, 20.0, -2.0), 3.0),  # below the base
    ((15.0, 24.0, 3.0), math.sqrt(8.0)),  # off the vertical edge (13, 22): (2, 2, 0)
    ((6.0, 17.0, 3.0), math.sqrt(2.0)),  # off the edge (7, 18): (-1, -1, 0)
    ((16.0, 24.0, 8.0), math.sqrt(22.0)),  # off the corner (13, 22, 5): (3, 2, 3)
]


@pytest.mark.parametrize(("point", "expected"), SDF_CASES)
def test_sdf_hand_values(box_module, point, expected):
    box = box_module.Box.from_config({"kind": "box", **SMALL}, "obstacles[0]")
    got = float(box.signed_distance(np.array(point)))
    assert got == pytest.approx(expected, abs=1e-6)  # NORM_EPS2 adds 1e-7 m inside
    if expected > 0:
        assert box_distance(np.array(point), SMALL) == pytest.approx(expected, abs=1e-12)


def test_fcl_box_agrees_with_the_sdf(box_module):
    from swarmpc.obstacles.fcl_geometry import fcl_signed_distance

    box = box_module.Box.from_config(TOWER, "obstacles[0]")
    rng = np.random.default_rng(3)
    pts = rng.uniform([0.0, -8.0, -20.0], [44.0, 36.0, 80.0], size=(400, 3))
    analytic = box.signed_distance(pts)
    assert (analytic < 0).any() and (analytic > 0).any()
    np.testing.assert_allclose(fcl_signed_distance(box, pts), analytic, rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"half_width_x_m": -3.0}, "half_width_x_m", "must be > 0, got -3.0"),
        ({"half_width_y_m": 0.0}, "half_width_y_m", "must be > 0, got 0.0"),
        ({"z_max_m": 1.0}, "z_max_m", "must be > z_min_m = 1.0"),
        ({"z_max_m": -4.0}, "z_max_m", "must be > z_min_m = 1.0"),
        ({"z_min_m": -1.0}, "z_min_m", "must be >= 0"),
        ({"x_m": "ten"}, "x_m", "must be a number"),
        ({"z_max_m": math.inf}, "z_max_m", "must be a finite number"),
        ({"height_m": 5.0}, "height_m", "unknown key"),
        ({"z_maxm": 5.0}, "z_maxm", "did you mean 'z_max_m'?"),
    ],
)
def test_bad_config_names_the_key(box_module, change, key, message):
    table = {"kind": "box", **SMALL, **change}
    with pytest.raises(ConfigurationError) as err:
        box_module.Box.from_config(table, "obstacles[3]")
    assert err.value.path == f"obstacles[3].{key}"
    assert str(err.value).startswith(f"obstacles[3].{key}: ")
    assert message in str(err.value)


def test_missing_top_is_refused(box_module):
    table = {k: v for k, v in SMALL.items() if k != "z_max_m"}
    with pytest.raises(ConfigurationError, match=r"obstacles\[0\]\.z_max_m: missing required key"):
        box_module.Box.from_config(table, "obstacles[0]")


def test_config_round_trip_and_parameter_row(box_module):
    box = box_module.Box.from_config({"kind": "box", "name": "b", **SMALL}, "obstacles[0]")
    assert box_module.Box.from_config(box.to_config(), "obstacles[0]") == box
    np.testing.assert_array_equal(box.parameter_row(), [10, 20, 3, 3, 2, 2, 0, 0])
    default_base = {k: v for k, v in SMALL.items() if k != "z_min_m"}
    assert box_module.Box.from_config(default_base, "obstacles[0]").z_min == 0.0


def _state(x, y, z, psi_deg=90.0, v=10.0):
    return np.array([x, y, v, math.radians(psi_deg), z, 0.0])


def test_tall_building_ahead_is_bypassed_around_the_circumscribed_circle(box_module):
    """R^xy = sqrt(10^2 + 6^2) = 11.66 m; eq. 16 at 30 m from the centre, 60 m below the
    roof: leap path 2 R + 2 sqrt(60^2 + 18.5^2) = 148.9 m > bypass pi R + 2 * 18.5 = 73.6 m."""
    box = box_module.Box(x=0.0, y=0.0, half_width_x=10.0, half_width_y=6.0, z_max=80.0)
    act = box.activation(_state(-30.0, 3.0, 20.0), SETTINGS)
    assert act.mode == "bypass" and act.detected
    assert act.xy_term == pytest.approx((0.0, 0.0, math.hypot(10.0, 6.0)))
    assert act.ray_distance == pytest.approx(3.0)  # heading +X, 3 m beside the centre


def test_low_building_ahead_is_leapt_to_roof_plus_protection_radius(box_module):
    """Roof 14 m, UAV at 10 m, 40 m from the centre of a 40 x 36 m block (R^xy = 26.9 m):
    leap path 53.8 + 2 sqrt(16 + 171.6) = 81.2 m < bypass 84.5 + 26.2 = 110.7 m."""
    box = box_module.Box(x=0.0, y=0.0, half_width_x=20.0, half_width_y=18.0, z_max=14.0)
    act = box.activation(_state(-40.0, 0.0, 10.0), SETTINGS)
    assert act.mode == "leap" and act.xy_term is None
    assert act.z_term[0] == pytest.approx(14.0 + RP)


def test_beside_a_tower_wall_inside_the_circle_does_not_leap(box_module):
    """3 m beside the long wall of a 20 x 12 m tower the UAV is inside the circle (10.3 m from
    the centre, R^xy = 11.66 m)
    but not over the footprint: eq. 16 decides (bypass: 143.3 m > 33.9 m), not the leap rule
    for a UAV already above the footprint, which still holds over the rectangle."""
    box = box_module.Box(x=0.0, y=0.0, half_width_x=10.0, half_width_y=6.0, z_max=80.0)
    assert box.activation(_state(-5.0, 9.0, 20.0, psi_deg=80.0), SETTINGS).mode == "bypass"
    assert box.activation(_state(-5.0, 5.0, 81.0), SETTINGS).mode == "leap"


def test_off_far_away_above_the_roof_and_below_an_elevated_base(box_module):
    box = box_module.Box(x=0.0, y=0.0, half_width_x=10.0, half_width_y=6.0, z_min=30.0, z_max=40.0)
    far = box.activation(_state(-120.0, 0.0, 35.0), SETTINGS)  # 110 m from the face > d^d
    assert not far.within_detection and not far.detected
    above = box.activation(_state(-15.0, 0.0, 40.0 + RP + 0.5), SETTINGS)
    assert above.within_detection and not above.detected and above.mode == "above"
    below = box.activation(_state(-15.0, 0.0, 30.0 - RP - 0.5), SETTINGS)
    assert below.within_detection and not below.detected and below.mode == "below"
    near_base = box.activation(_state(-15.0, 0.0, 30.0 - RP + 0.5), SETTINGS)
    assert near_base.detected

"""The third-party ellipsoid obstacle of ``examples/ellipsoid_obstacle``, installed the way a
user would.

The plugin directory is copied to a temporary directory (so the build leaves nothing in the
source tree) and installed with ``python -m pip install --no-deps --target <tmp>/site``
(:mod:`plugin_install`). Everything that needs the entry point runs in a fresh interpreter
with ``PYTHONPATH=<site>`` prepended, so that the registry of this test process is not
changed. The geometry checks import the installed module from the site directory in this
process.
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

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("pip") is None,
    reason="pip is not available in this interpreter: the plugin cannot be installed",
)

PLUGIN_DIR = Path(__file__).resolve().parents[1] / "examples" / "ellipsoid_obstacle"
SETTINGS = MPCSettings()  # R^p = 2 m, d^d = 105 m
RP = SETTINGS.protection_radius
#: a feasible plan's summed constraint violation is at most the shared feasibility tolerance
CLEARANCE_TOL = SETTINGS.feasibility_tolerance + 1e-9

#: UAV A flies at z = 20 m towards a flat cell ahead of it (its reference runs towards the
#: cell's centre); UAV B, 300 m away, flies level beside a tall cell with a cylinder on its
#: other side
CELL = {
    "kind": "ellipsoid",
    "name": "cell",
    "x_m": 40.0,
    "y_m": 3.0,
    "z_m": 20.0,
    "semi_axis_x_m": 12.0,
    "semi_axis_y_m": 9.0,
    "semi_axis_z_m": 6.0,
}
TALL = {
    "kind": "ellipsoid",
    "name": "tall",
    "x_m": 330.0,
    "y_m": 9.0,
    "z_m": 20.0,
    "semi_axis_x_m": 6.0,
    "semi_axis_y_m": 5.0,
    "semi_axis_z_m": 40.0,
}
CYLINDER = {
    "kind": "cylinder",
    "name": "mast",
    "x_m": 330.0,
    "y_m": -12.0,
    "radius_m": 5.0,
    "height_m": 40.0,
}
#: [x, y, v, psi, z, lambda] (m, m, m/s, rad, m, m/s) at k = 0; psi = 90 deg heads +X
UAVS = [[0.0, 0.0, 10.0, math.pi / 2, 20.0, 0.0], [300.0, 0.0, 10.0, math.pi / 2, 20.0, 0.0]]
#: reference of each UAV: x = x0 + 5 + 10 t, constant y and z (m), t = 0.5 s steps
REF_YZ = [(3.0, 20.0), (4.0, 20.0)]

RUN_MPC = textwrap.dedent(
    """
    import inspect, json, math, sys
    import numpy as np
    from swarmpc.framework.core import registry
    from swarmpc.framework.plugins.contracts import check_obstacle
    from swarmpc.framework.control.controller import SwarmController
    from swarmpc.framework.core.settings import MPCSettings
    from swarmpc.framework.control.simulator import make_solver
    from swarmpc.models.semi_decoupled import SemiDecoupledModel
    from swarmpc.obstacles.fcl_geometry import fcl_signed_distance

    cfg = json.loads(sys.argv[1])
    out = {"names": registry.obstacles.names()}
    entry = next(e for e in registry.obstacles.entries() if e.name == "ellipsoid")
    out["origin"], out["target"] = entry.origin, entry.target
    Ellipsoid = registry.obstacles.get("ellipsoid")
    out["file"] = inspect.getfile(Ellipsoid)
    try:
        check_obstacle(Ellipsoid)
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
    out["runs"] = {}
    for name, options in (("apcmpio", {}), ("ipopt", {"max_wall_time": 30.0})):
        problems = []
        ctrl = SwarmController(
            model=SemiDecoupledModel(), obstacles=obstacles, settings=settings,
            solver=make_solver(name, options), dt=0.5, seed=0,
            problem_hook=lambda p, meta: problems.append((meta["uav"], meta["part"], p)),
        )
        records = ctrl.step(0, states, ref, states[0])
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
    print(json.dumps(out))
    """
)


# --- installation ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The plugin installed with pip into a fresh target directory."""
    return install(PLUGIN_DIR, tmp_path_factory.mktemp("ellipsoid_plugin"))


@pytest.fixture(scope="module")
def module(site):
    """``swarmpc_ellipsoid`` imported from the installed copy (site on sys.path meanwhile)."""
    with imported_from(site, "swarmpc_ellipsoid") as mod:
        yield mod


@pytest.fixture(scope="module")
def mpc_run(site, tmp_path_factory) -> dict:
    """The JSON printed by :data:`RUN_MPC` in a fresh interpreter that sees the plugin."""
    cfg = {"obstacles": [CELL, TALL, CYLINDER], "uavs": UAVS, "ref_yz": REF_YZ}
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


# --- discovery, contract and the MPC step (subprocess) ---------------------------------------


def test_ellipsoid_is_discovered_through_the_entry_point_and_meets_the_contract(mpc_run, site):
    assert "ellipsoid" in mpc_run["names"]
    assert mpc_run["origin"] == "entry point (swarmpc-ellipsoid-obstacle 0.1.0)"
    assert mpc_run["target"] == "swarmpc_ellipsoid:Ellipsoid"
    assert Path(mpc_run["file"]).is_relative_to(site)  # the installed copy, not the sources
    assert mpc_run["contract"] == "ok"
    # a third-party kind next to a built-in one in the dispatch table of the kernel
    assert mpc_run["kind_table"] == ["cylinder", "ellipsoid"]


@pytest.mark.parametrize("solver", ["apcmpio", "ipopt"])
def test_plans_next_to_an_ellipsoid_are_feasible_and_keep_the_clearance(mpc_run, solver):
    """UAV A's reference runs into the flat cell's protection zone, UAV B's passes between
    the tall cell and the mast; every predicted position keeps R^p from every obstacle by
    FCL (the planner's bound is below the true distance, so FCL's clearance may be larger)."""
    cell, tall = mpc_run["runs"][solver]
    assert ["cell", "avoid"] in cell["active"]
    for run, names in ((cell, ("cell",)), (tall, ("tall", "mast"))):
        assert run["feasible"] and run["status"] == "ok"
        pos = np.array(run["positions"])
        assert pos.shape[0] >= run["horizon"] + 1 and pos.shape[1] == 3  # N_s >= N_p steps
        for name in names:
            assert run["fcl_clearance"][name] >= RP - CLEARANCE_TOL
    assert cell["ref_clearance"]["cell"] < RP  # the reference alone would intrude


def test_storm_scenario_checks_only_with_the_plugin_installed(site):
    storm = str(PLUGIN_DIR / "storm.toml")
    cmd = [sys.executable, "-m", "swarmpc", "check", storm]
    ok = subprocess.run(cmd, capture_output=True, text=True, env=env_with(site), check=False)
    assert ok.returncode == 0, ok.stderr
    assert "obstacles  2 (2 ellipsoid)" in ok.stdout
    try:
        importlib.metadata.distribution("swarmpc-ellipsoid-obstacle")
    except importlib.metadata.PackageNotFoundError:
        bare = subprocess.run(cmd, capture_output=True, text=True, env=env_with(None), check=False)
        assert bare.returncode == 2
        assert "obstacles[0].kind: unknown obstacle kind 'ellipsoid'" in bare.stderr


# --- geometry, configuration and activation (this process) ----------------------------------

SMALL = {
    "x_m": 10.0,
    "y_m": 20.0,
    "z_m": 30.0,
    "semi_axis_x_m": 8.0,
    "semi_axis_y_m": 4.0,
    "semi_axis_z_m": 2.0,
}


def _small(module):
    return module.Ellipsoid.from_config({"kind": "ellipsoid", **SMALL}, "obstacles[0]")


@pytest.mark.parametrize(
    ("point", "expected"),
    [
        ((10.0, 20.0, 35.0), 3.0),  # 3 m above the top: along the shortest semi-axis, exact
        ((10.0, 20.0, 32.0), 0.0),  # on the top
        ((18.0, 20.0, 30.0), 0.0),  # on the end of the longest semi-axis
        ((10.0, 20.0, 30.0), -2.0),  # centre: 2 m below the top (the nearest surface)
    ],
)
def test_sdf_hand_values(module, point, expected):
    got = float(_small(module).signed_distance(np.array(point)))
    assert got == pytest.approx(expected, abs=1e-6)


def test_bound_is_below_fcl_distance_outside_and_signs_agree(module):
    from swarmpc.obstacles.fcl_geometry import fcl_signed_distance

    e = _small(module)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-5.0, 10.0, 22.0], [25.0, 30.0, 38.0], size=(500, 3))
    bound = e.signed_distance(pts)
    exact = fcl_signed_distance(e, pts)
    outside = bound > 1e-6
    assert outside.sum() > 300 and (bound < 0).sum() > 5
    assert np.all(bound[outside] <= exact[outside] + 1e-6)
    assert np.array_equal(bound < -1e-6, exact < -1e-6)
    # along the longest semi-axis the bound is conservative by a / min(a, b, c) near the surface
    p = np.array([[10.0 + 8.0 + 0.1, 20.0, 30.0]])
    assert float(e.signed_distance(p)[0]) == pytest.approx(0.1 * 2.0 / 8.0, rel=1e-3)
    assert float(fcl_signed_distance(e, p)[0]) == pytest.approx(0.1, abs=1e-5)


def test_bound_is_one_lipschitz(module):
    e = _small(module)
    rng = np.random.default_rng(4)
    a = rng.uniform([-10.0, 5.0, 15.0], [30.0, 35.0, 45.0], size=(2000, 3))
    b = a + rng.normal(0.0, 1.0, size=a.shape)
    ratio = np.abs(e.signed_distance(a) - e.signed_distance(b)) / np.linalg.norm(a - b, axis=1)
    assert ratio.max() <= 1.0 + 1e-9


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"semi_axis_x_m": -3.0}, "semi_axis_x_m", "must be > 0, got -3.0"),
        ({"semi_axis_z_m": 0.0}, "semi_axis_z_m", "must be > 0, got 0.0"),
        ({"x_m": "ten"}, "x_m", "must be a finite number, got 'ten' (a string)"),
        ({"z_m": math.inf}, "z_m", "must be a finite number"),
        ({"radius_m": 5.0}, "radius_m", "unknown key"),
        ({"semi_axis_xm": 5.0}, "semi_axis_xm", "did you mean 'semi_axis_x_m'?"),
    ],
)
def test_bad_config_names_the_key(module, change, key, message):
    table = {"kind": "ellipsoid", **SMALL, **change}
    with pytest.raises(ConfigurationError) as err:
        module.Ellipsoid.from_config(table, "obstacles[3]")
    assert err.value.path == f"obstacles[3].{key}"
    assert str(err.value).startswith(f"obstacles[3].{key}: ")
    assert message in str(err.value)


def test_config_round_trip_and_parameter_row(module):
    e = module.Ellipsoid.from_config({"kind": "ellipsoid", "name": "e", **SMALL}, "obstacles[0]")
    assert module.Ellipsoid.from_config(e.to_config(), "obstacles[0]") == e
    row = e.parameter_row()
    assert row.shape == (module.Ellipsoid.PARAM_WIDTH,)
    np.testing.assert_array_equal(row[:7], [10, 20, 30, 8, 4, 2, 2])
    assert not row[7:].any()


def _state(x, y, z, psi_deg=90.0, v=10.0):
    return np.array([x, y, v, math.radians(psi_deg), z, 0.0])


def test_activation_on_the_bounding_sphere(module):
    e = _small(module)
    ahead = e.activation(_state(-20.0, 21.0, 30.5), SETTINGS)
    assert ahead.mode == "avoid" and ahead.detected
    r_xy = 8.0 * math.sqrt(1.0 - (0.5 / 2.0) ** 2)  # max(a, b) at the UAV's altitude
    assert ahead.xy_term == pytest.approx((10.0, 20.0, r_xy))
    assert ahead.z_term[0] == pytest.approx(30.5 + SETTINGS.delta_h)  # away from the centre
    beside = e.activation(_state(-20.0, 31.0, 30.0), SETTINGS)  # ray 11 m off: > R^p + 8
    assert not beside.detected
    far = e.activation(_state(-200.0, 20.0, 30.0), SETTINGS)
    assert not far.within_detection

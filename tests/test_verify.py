"""``swarmpc verify``: a real short paper run is certified; tampered copies are not."""

from __future__ import annotations

import csv
import json
import math
import shutil
import textwrap

import numpy as np
import pytest

from swarmpc.cli import main
from swarmpc.framework.analysis.results import write_results
from swarmpc.framework.analysis.verify import (
    CHECK_TITLES,
    SUBSTEPS,
    closest_approach,
    verify_result,
)
from swarmpc.framework.control.simulator import RunResult, simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.obstacles.fcl_geometry import fcl_signed_distance

TAU = 0.5


# --------------------------------------------------------------------------- helpers


def read_rows(directory):
    with open(directory / "trajectory.csv", newline="") as fh:
        reader = csv.DictReader(fh)
        return reader.fieldnames, list(reader)


def write_rows(directory, fields, rows):
    with open(directory / "trajectory.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def positions(rows, names):
    """Positions (K + 1, n, 3) from trajectory rows (independent of swarmpc's reader)."""
    K = len(rows) // len(names) - 1
    P = np.zeros((K + 1, len(names), 3))
    for r in rows:
        P[round(float(r["t"]) / TAU), names.index(r["uav"])] = [float(r[c]) for c in "xyz"]
    return P


def tampered(src, dst, edit):
    """Copy the result directory ``src`` to ``dst`` and apply ``edit(rows)`` to its CSV."""
    shutil.copytree(src, dst)
    fields, rows = read_rows(dst)
    edit(rows)
    write_rows(dst, fields, rows)
    return dst


def row_of(rows, t, uav):
    return next(r for r in rows if float(r["t"]) == t and r["uav"] == uav)


# --------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def good_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify_good") / "run"
    run = simulate(load_scenario(None, overrides=["scenario.duration_s=20"]))
    write_results(run, out)
    return out


@pytest.fixture(scope="module")
def good(good_dir):
    return verify_result(good_dir)


# --------------------------------------------------------------------------- the real run


def test_short_paper_run_is_certified(good):
    assert good.passed, good.text()
    assert good.steps == 40 and good.n_uav == 6
    assert [c.name for c in good.checks] == list(CHECK_TITLES)
    assert good.check("resimulation").worst <= 1e-9
    assert good.summary_agrees is True
    assert "CERTIFIED" in good.text() and "NOT CERTIFIED" not in good.text()


def test_summary_json_holds_the_certificate(good, good_dir):
    summary = json.loads((good_dir / "summary.json").read_text())
    assert summary["certificate"]["certified"] is True
    assert summary["certificate"]["failed_checks"] == []
    assert list(summary["certificate"]["checks"]) == [c.name for c in good.checks[:-1]]
    assert summary["collisions"] == summary["collisions_at_samples"] == 0
    cont = good.check("clearance_continuous")
    assert summary["min_clearance_m"] == cont.worst
    assert summary["min_clearance_m"] <= summary["min_clearance_at_samples_m"]
    assert summary["min_separation_along_steps_m"] == good.check("separation_continuous").worst
    assert good.check("workspace").passed and summary["workspace_min_margin_m"] is None
    fields = good.check("summary_agreement").detail["fields"]
    assert {"collisions", "min_clearance_m", "certificate.certified"} <= set(fields)


def test_sampled_figures_match_an_independent_computation(good, good_dir):
    sc = load_scenario(good_dir / "scenario.toml")
    _, rows = read_rows(good_dir)
    P = positions(rows, list(sc.uav_names))
    # clearance: the analytic sdf (not FCL) over every sample
    sd = np.stack([o.signed_distance(P) for o in sc.obstacles])
    assert good.check("clearance_sampled").worst == pytest.approx(sd.min(), abs=1e-6)
    # separation: brute force over every pair
    d = np.linalg.norm(P[:, :, None] - P[:, None, :], axis=-1)
    d[:, np.arange(6), np.arange(6)] = np.inf
    sep = good.check("separation_sampled")
    assert sep.worst == pytest.approx(d.min(), abs=1e-12)
    k, i, j = np.unravel_index(np.argmin(d), d.shape)
    assert {sep.where["uav"], sep.where["other"]} == {sc.uav_names[i], sc.uav_names[j]}
    assert sep.where["t"] == pytest.approx(k * TAU)
    # the start above jungle area 1 is an intrusion that is reported, not a failure
    pz = good.check("protection_zone")
    summary = json.loads((good_dir / "summary.json").read_text())
    assert pz.detail["intrusions"] == summary["protection_zone_intrusions"] > 0
    assert pz.detail["growth_samples_metrics_rule"] == summary["intrusion_growth_after_start"]
    assert pz.detail["growth_samples_beyond_tolerance"] == 0


def test_continuous_figures_match_a_dense_sampling(good, good_dir):
    sc = load_scenario(good_dir / "scenario.toml")
    _, rows = read_rows(good_dir)
    P = positions(rows, list(sc.uav_names))
    s = np.linspace(0.0, 1.0, 2001)  # spacing <= 7.5 m / 2000: a minimum is off by < 2 mm
    seg = P[:-1, :, None] + s[None, None, :, None] * (P[1:] - P[:-1])[:, :, None]  # (K,n,S,3)
    cont = good.check("clearance_continuous")
    for o in sc.obstacles:
        dense = float(o.signed_distance(seg).min())  # the analytic sdf, not FCL
        found = cont.detail["by_obstacle_m"][o.name]
        assert dense - 2e-3 <= found <= dense + 1e-3 + 1e-6, o.name  # located to 1 mm
        assert cont.detail["lower_bound_by_obstacle_m"][o.name] <= dense + 1e-6, o.name
    # the samples are points of the chords: the continuous figure is never above the sampled
    sampled = good.check("clearance_sampled").detail["by_obstacle_m"]
    assert all(cont.detail["by_obstacle_m"][n] <= sampled[n] + 1e-9 for n in sampled)
    # pairs: the closed form against the dense sampling
    a, b = np.triu_indices(6, 1)
    dense_pair = np.linalg.norm(seg[:, a] - seg[:, b], axis=-1).min()
    sep = good.check("separation_continuous")
    assert dense_pair - 1e-3 <= sep.worst <= dense_pair + 1e-12
    assert sep.worst < good.check("separation_sampled").worst  # the chord dips between samples
    assert sep.detail["fcl_agrees"]


def test_closest_approach_closed_form():
    r0 = np.array([[-3.0, 1.0, 0.0], [2.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    r1 = np.array([[3.0, 1.0, 0.0], [4.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    d, s = closest_approach(r0, r1)
    np.testing.assert_allclose(d, [1.0, 2.0, math.sqrt(3.0)])
    np.testing.assert_allclose(s, [0.5, 0.0, 0.0])


# --------------------------------------------------------------------------- tampering


def test_uav_moved_into_an_obstacle_fails_resimulation_and_clearance(good_dir, tmp_path):
    def move(rows):
        r = row_of(rows, 5.0, "UAV3")
        r["x"], r["y"], r["z"] = "148.0", "46.0", "5.0"  # centre of jungle area 2 (h = 10 m)

    cert = verify_result(tampered(good_dir, tmp_path / "moved", move))
    assert not cert.passed
    res = cert.check("resimulation")
    assert not res.passed
    assert (
        res.detail["first_mismatch"]["t"] == 5.0 and res.detail["first_mismatch"]["uav"] == "UAV3"
    )
    assert res.detail["samples_off"] == 1  # the next rows still follow from the untouched state
    clr = cert.check("clearance_sampled")
    assert not clr.passed and clr.detail["collisions"] == 1
    assert clr.where == {"t": 5.0, "uav": "UAV3", "obstacle": "jungle area 2", "states": "recorded"}
    assert clr.worst == pytest.approx(-5.0, abs=1e-6)  # 5 m below the top, 31 m from the side
    assert not cert.check("clearance_continuous").passed
    assert cert.summary_agrees is False  # summary.json still claims 0 collisions
    assert "t = 5 s UAV3 (jungle area 2)" in cert.text()


def test_changed_control_fails_resimulation(good_dir, tmp_path):
    def change(rows):
        r = row_of(rows, 3.0, "UAV2")
        r["v_cmd"] = repr(float(r["v_cmd"]) + 1.0)

    cert = verify_result(tampered(good_dir, tmp_path / "control", change))
    res = cert.check("resimulation")
    assert not res.passed and not cert.passed
    # eq. 3: the speed moves first, by (1 m/s) tau / beta_v = 0.5 m/s at t = 3.5 s
    assert res.detail["first_mismatch"] == {"t": 3.5, "uav": "UAV2", "state": "v"}
    assert res.detail["max_by_state"]["v"] >= 0.5 - 1e-9


def test_scaled_recorded_speeds_fail_table5(good_dir, tmp_path):
    def scale(rows):
        for r in rows:
            r["v"] = repr(1.6 * float(r["v"]))

    d = tampered(good_dir, tmp_path / "speeds", scale)
    cert = verify_result(d)
    t5 = cert.check("table5")
    assert not t5.passed
    _, rows = read_rows(d)
    too_fast = sum(float(r["v"]) > 15.0 + 1e-6 for r in rows)
    assert too_fast > 0
    assert t5.where["states"] == "recorded"
    assert t5.detail["violations"]["v_bounds"] == too_fast


def test_scaled_speed_commands_fail_table5_on_the_resimulated_flight(good_dir, tmp_path):
    def scale(rows):
        for r in rows:
            if r["v_cmd"]:
                r["v_cmd"] = repr(2.0 * float(r["v_cmd"]))

    cert = verify_result(tampered(good_dir, tmp_path / "commands", scale))
    t5 = cert.check("table5")
    assert not t5.passed and t5.where["states"] == "resimulated"
    assert t5.detail["violations"]["dv_rate"] > 0
    assert t5.detail["other_flight"]["passed"]  # the recorded states themselves are fine
    assert not cert.check("resimulation").passed


# --------------------------------------------------------------------------- between samples

THIN_POST = """
[scenario]
name = "thin-post"
description = "a 0.2 m post between two samples of UAV A"
duration_s = 1.0
dt_s = 0.5
seed = 0

[model]
kind = "semi_decoupled"

[leader]
x_m = 10.0
y_m = 0.0
z_m = 10.0
v_mps = 10.0
psi_deg = 0.0
lambda_mps = 0.0

[[leader.segments]]
t_start_s = 0.0
t_end_s = 1.0
v_mps = 10.0
yaw_rate_degps = 0.0
climb_rate_mps = 0.0

[[uavs]]
name = "A"
x_m = 0.0
y_m = 0.0
z_m = 10.0
v_mps = 10.0
psi_deg = 0.0
lambda_mps = 0.0

[[uavs]]
name = "B"
x_m = 20.0
y_m = 0.0
z_m = 10.0
v_mps = 10.0
psi_deg = 0.0
lambda_mps = 0.0

[[formation]]
t_start_s = 0.0
t_end_s = 1.0
shape = "line"
offsets_m = [[0.0, -10.0, 0.0], [0.0, 10.0, 0.0]]

[[obstacles]]
kind = "cylinder"
name = "post"
x_m = 0.0
y_m = 2.75
radius_m = 0.1
height_m = 30.0
"""


CROSSING = (
    THIN_POST.replace('name = "thin-post"', 'name = "crossing"')
    .replace(
        "x_m = 0.0\ny_m = 0.0\nz_m = 10.0\nv_mps = 10.0\npsi_deg = 0.0",
        "x_m = 0.0\ny_m = -3.75\nz_m = 10.0\nv_mps = 15.0\npsi_deg = 0.0",
    )
    .replace(
        "x_m = 20.0\ny_m = 0.0\nz_m = 10.0\nv_mps = 10.0\npsi_deg = 0.0",
        "x_m = -3.75\ny_m = 0.0\nz_m = 10.0\nv_mps = 15.0\npsi_deg = 90.0",
    )
    .replace("x_m = 0.0\ny_m = 2.75\nradius_m = 0.1", "x_m = 100.0\ny_m = 100.0\nradius_m = 1.0")
)


def straight_flight_dir(directory, toml=THIN_POST):
    """Write a result directory of two UAVs flying straight under hold controls (eq. 3)."""
    directory.mkdir()
    (directory / "source.toml").write_text(textwrap.dedent(toml))
    sc = load_scenario(directory / "source.toml")
    K, n = sc.n_steps, sc.n_uav
    X = np.empty((K + 1, n, 6))
    X[0] = sc.initial_states
    U = np.empty((K, n, 3))
    for k in range(K):
        U[k] = [sc.model.hold_control(x) for x in X[k]]
        X[k + 1] = sc.model.step_batch(X[k], U[k], sc.dt)
    run = RunResult(
        scenario=sc,
        solver_name="hold",
        seed=0,
        times=sc.dt * np.arange(K + 1),
        states=X,
        controls=U,
        reference=np.zeros((K + 1, n, 4)),
        leader=sc.leader.states(K + 1),
        horizon=np.zeros((K, n), dtype=int),
        priority=np.zeros((K, n), dtype=int),
        cost=np.zeros((K, n)),
        violation=np.zeros((K, n)),
        solve_time=np.zeros((K, n)),
        status=[["ok"] * n for _ in range(K)],
        fallback=[[None] * n for _ in range(K)],
        active=[[[] for _ in range(n)] for _ in range(K)],
        steps_done=K,
    )
    write_results(run, directory)
    (directory / "source.toml").unlink()
    return directory


def test_thin_obstacle_between_samples_fails_only_the_continuous_check(tmp_path):
    d = straight_flight_dir(tmp_path / "thin")
    _, rows = read_rows(d)
    P = positions(rows, ["A", "B"])
    np.testing.assert_allclose(P[:, 0, 1], [0.0, 5.0, 10.0], atol=1e-12)  # A: y = 0, 5, 10
    sc = load_scenario(d / "scenario.toml")
    post = sc.obstacles[0]
    # even the uniform sub-samples of A's first step miss the post (y = 2.5 and 3.0)
    sub = P[0, 0] + np.linspace(0, 1, SUBSTEPS + 1)[:, None] * (P[1, 0] - P[0, 0])
    assert fcl_signed_distance(post, sub).min() == pytest.approx(0.15, abs=1e-9)

    cert = verify_result(d)
    assert cert.check("resimulation").passed
    assert cert.check("clearance_sampled").passed
    assert cert.check("clearance_sampled").worst == pytest.approx(2.15, abs=1e-9)  # y = 5
    assert cert.check("protection_zone").passed and cert.check("separation_sampled").passed
    cont = cert.check("clearance_continuous")
    assert not cont.passed and not cert.passed
    assert cont.where["uav"] == "A" and cont.where["obstacle"] == "post"
    assert 0.0 < cont.where["t"] < 0.5
    assert cont.worst == pytest.approx(-0.1, abs=1e-6)  # A crosses the post's axis
    assert cont.detail["ccd_collisions"] == 1 and cont.detail["subsample_collisions"] == 1
    assert cont.detail["ccd_first_collision"]["t"] == pytest.approx(0.265, abs=1e-3)  # y = 2.65
    assert cert.check("separation_continuous").passed


def test_paths_crossing_between_samples_fail_the_continuous_separation(tmp_path):
    d = straight_flight_dir(tmp_path / "cross", CROSSING)
    _, rows = read_rows(d)
    P = positions(rows, ["A", "B"])
    # A flies +y through the origin, B flies +x through it, both reach it at t = 0.25 s
    np.testing.assert_allclose(P[1], [[0.0, 3.75, 10.0], [3.75, 0.0, 10.0]], atol=1e-12)
    cert = verify_result(d)
    assert cert.check("resimulation").passed
    sep = cert.check("separation_sampled")
    assert sep.passed and sep.worst == pytest.approx(3.75 * math.sqrt(2.0))
    cont = cert.check("separation_continuous")
    assert not cont.passed and not cert.passed
    assert cont.worst == pytest.approx(0.0, abs=1e-9)
    assert cont.where["t"] == pytest.approx(0.25)
    assert {cont.where["uav"], cont.where["other"]} == {"A", "B"}
    assert cont.detail["fcl_ccd_contacts"] == 1 and cont.detail["fcl_agrees"]


def test_a_near_miss_between_samples_fails_at_two_protection_radii(tmp_path):
    # the crossing of above with B 3 m higher: 6.06 m apart at both samples, 3 m at the
    # crossing, between R^p and 2 R^p: the planner's separation row (>= 2 R^p along the
    # step) would not have allowed it, so verify does not certify it
    toml = CROSSING.replace(
        "x_m = -3.75\ny_m = 0.0\nz_m = 10.0", "x_m = -3.75\ny_m = 0.0\nz_m = 13.0"
    )
    d = straight_flight_dir(tmp_path / "near", toml)
    cert = verify_result(d)
    sampled = cert.check("separation_sampled")
    assert sampled.passed and sampled.worst == pytest.approx(math.sqrt(2 * 3.75**2 + 9.0))
    cont = cert.check("separation_continuous")
    assert cont.worst == pytest.approx(3.0, abs=1e-9)
    assert not cont.passed and not cert.passed
    assert cont.detail["required_m"] == 4.0 and cont.detail["steps_below"] == 1
    assert cont.detail["fcl_ccd_contacts"] == 1 and cont.detail["fcl_agrees"]
    summary = json.loads((d / "summary.json").read_text())
    assert summary["separation_violations_along_steps"] == 1


# --------------------------------------------------------------------------- command line


def test_cli_exit_codes(good_dir, tmp_path, capsys):
    assert main(["verify", str(good_dir)]) == 0
    out = capsys.readouterr().out
    assert f"CERTIFIED: all {len(CHECK_TITLES)} checks pass" in out and "FAIL " not in out
    assert len(CHECK_TITLES) == 9

    def change(rows):
        row_of(rows, 1.0, "UAV4")["psi_cmd"] = "0.0"

    bad = tampered(good_dir, tmp_path / "bad", change)
    assert main(["verify", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  re-simulation" in out and "NOT CERTIFIED" in out

    assert main(["verify", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nowhere" in err[0] and "no such directory" in err[0]


def test_cli_json(good_dir, tmp_path, capsys):
    target = tmp_path / "cert.json"
    assert main(["verify", str(good_dir), "--json", str(target)]) == 0
    data = json.loads(target.read_text())
    assert set(data) >= {"directory", "scenario", "passed", "failed", "checks", "steps"}
    assert data["passed"] is True and data["failed"] == [] and data["steps"] == 40
    assert list(data["checks"]) == list(CHECK_TITLES)
    for check in data["checks"].values():
        assert set(check) == {"name", "passed", "summary", "worst", "where", "detail"}
        assert check["passed"] is True
    where = data["checks"]["clearance_continuous"]["where"]
    assert set(where) >= {"t", "uav", "obstacle"}
    capsys.readouterr()


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda rows: row_of(rows, 2.0, "UAV2").update(x="abc"), "column x: not a number: 'abc'"),
        (lambda rows: row_of(rows, 2.0, "UAV2").update(uav="UAV9"), "unknown UAV 'UAV9'"),
        (lambda rows: row_of(rows, 2.0, "UAV2").update(t="2.2"), "not a sample time"),
        (lambda rows: row_of(rows, 2.0, "UAV2").update(v_cmd=""), "column v_cmd: empty cell"),
        (
            lambda rows: row_of(rows, 2.0, "UAV2").update(v_cmd="", psi_cmd="", z_cmd=""),
            "empty control of UAV2",
        ),
        (lambda rows: rows.remove(row_of(rows, 2.0, "UAV2")), "no row for UAV2 at t = 2 s"),
    ],
)
def test_malformed_trajectory_is_a_user_error(good_dir, tmp_path, capsys, edit, needle):
    d = tampered(good_dir, tmp_path / "malformed", edit)
    with pytest.raises(ConfigurationError) as exc:
        verify_result(d)
    assert "trajectory.csv" in str(exc.value) and needle in str(exc.value)
    assert main(["verify", str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_row_number_and_missing_column_are_named(good_dir, tmp_path):
    d = tampered(good_dir, tmp_path / "row", lambda rows: rows[3].update(z="nan"))
    with pytest.raises(
        ConfigurationError, match=r"trajectory\.csv: row 5: column z: must be finite"
    ):
        verify_result(d)
    shutil.rmtree(d)
    shutil.copytree(good_dir, d)
    fields, rows = read_rows(d)
    fields = [f for f in fields if f != "lambda"]
    write_rows(d, fields, [{k: r[k] for k in fields} for r in rows])
    with pytest.raises(ConfigurationError, match="missing column.*lambda"):
        verify_result(d)


def test_not_a_result_directory(tmp_path):
    with pytest.raises(ConfigurationError, match="not a result directory"):
        verify_result(tmp_path)

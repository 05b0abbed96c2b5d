"""``summary.json`` and the ``swarmpc run`` summary line report what ``swarmpc verify`` finds.

A hand-made recorded flight (two UAVs under hold controls, eq. 3) crosses a thin wall, a
cylinder of radius 0.8 m, between two samples: both samples are 2.95 m from it, outside the
protection zone, so a count at the samples sees nothing. The continuous checks find the step,
``summary.json`` counts it (``collisions``; ``collisions_at_samples`` stays 0), the summary line
says so and ends with NOT CERTIFIED, and ``swarmpc verify`` fails the directory on the same
numbers. A ``summary.json`` edited to hide the collision fails ``summary_agreement``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_verify import straight_flight_dir

from swarmpc.cli import main
from swarmpc.commands.run_cmd import summary_line
from swarmpc.framework.analysis.verify import FLIGHT_CHECKS, verify_result
from swarmpc.framework.control.simulator import RunResult
from swarmpc.framework.io.scenario import load_scenario

HEADER = """
[scenario]
name = "thin-wall"
duration_s = 1.0
dt_s = 0.5

[leader]
x_m = 15.0
y_m = 0.0
z_m = 10.0
v_mps = 15.0
psi_deg = 0.0

[[leader.segments]]
t_start_s = 0.0
t_end_s = 1.0
v_mps = 15.0

[[uavs]]
name = "A"
x_m = 0.0
y_m = 0.0
z_m = 10.0
v_mps = 15.0
psi_deg = 0.0

[[uavs]]
name = "B"
x_m = 30.0
y_m = 0.0
z_m = 10.0
v_mps = 15.0
psi_deg = 0.0

[[formation]]
t_start_s = 0.0
t_end_s = 1.0
shape = "line"
offsets_m = [[0.0, -15.0, 0.0], [0.0, 15.0, 0.0]]
"""

#: a wall 0.8 m thick across A's first step: A flies +y at 15 m/s, samples y = 0, 7.5, 15
WALL = """
[[obstacles]]
kind = "cylinder"
name = "wall"
x_m = 0.0
y_m = 3.75
radius_m = 0.8
height_m = 30.0
"""

#: the same wall, 100 m to the side
FAR_WALL = WALL.replace("x_m = 0.0", "x_m = -100.0")


def read_summary(directory):
    return json.loads((directory / "summary.json").read_text())


def edit_summary(directory, edit):
    summary = read_summary(directory)
    edit(summary)
    (directory / "summary.json").write_text(json.dumps(summary, indent=2))


@pytest.fixture()
def wall_dir(tmp_path):
    return straight_flight_dir(tmp_path / "wall", HEADER + WALL)


@pytest.fixture()
def clear_dir(tmp_path):
    return straight_flight_dir(tmp_path / "clear", HEADER + FAR_WALL)


def test_the_wall_lies_between_two_samples(wall_dir):
    sc = load_scenario(wall_dir / "scenario.toml")
    wall = sc.obstacles[0]
    y = np.array([0.0, 7.5, 15.0])
    samples = np.stack([np.zeros(3), y, np.full(3, 10.0)], axis=-1)
    np.testing.assert_allclose(wall.signed_distance(samples), [2.95, 2.95, 10.45], atol=1e-12)
    assert 2.95 > sc.mpc.protection_radius  # no sample is even in the protection zone


def test_summary_json_counts_the_step_through_the_wall(wall_dir):
    s = read_summary(wall_dir)
    assert s["collisions"] == 1  # A's first step
    assert s["collisions_at_samples"] == 0
    assert s["deepest_penetration_m"] == pytest.approx(0.8, abs=1e-6)  # through the axis
    assert s["min_clearance_m"] == pytest.approx(-0.8, abs=1e-6)
    assert s["min_clearance_at_samples_m"] == pytest.approx(2.95, abs=1e-6)
    assert s["clearance_by_obstacle_m"]["wall"] == pytest.approx(-0.8, abs=1e-6)
    assert s["protection_zone_intrusions"] == 0
    assert s["min_separation_m"] == pytest.approx(30.0)
    assert s["min_separation_along_steps_m"] == pytest.approx(30.0)
    assert s["workspace_min_margin_m"] is None and s["workspace_violations"] == 0
    cert = s["certificate"]
    assert cert["certified"] is False
    assert cert["failed_checks"] == ["clearance_continuous"]
    assert list(cert["checks"]) == list(FLIGHT_CHECKS)
    for check in cert["checks"].values():
        assert set(check) == {"passed", "worst", "summary"}
    assert cert["checks"]["clearance_continuous"]["worst"] == pytest.approx(-0.8, abs=1e-6)


def test_summary_line_counts_the_step_and_ends_not_certified(wall_dir):
    line = summary_line(read_summary(wall_dir), wall_dir)
    assert "\n" not in line
    assert "1 step through an obstacle (0 samples inside, deepest 0.800 m)" in line
    assert "min clearance along steps -0.800 m (samples 2.950 m)" in line
    assert "min separation along steps 30.000 m (samples 30.000 m)" in line
    assert "workspace unbounded" in line and "Table 5 violations 0" in line
    assert line.endswith("failed: clearance_continuous; NOT CERTIFIED")


def hold_run(sc, **_):
    """A RunResult of ``sc`` flown under hold controls (eq. 3), in place of the closed loop."""
    K, n = sc.n_steps, sc.n_uav
    X = np.empty((K + 1, n, 6))
    X[0] = sc.initial_states
    U = np.empty((K, n, 3))
    for k in range(K):
        U[k] = [sc.model.hold_control(x) for x in X[k]]
        X[k + 1] = sc.model.step_batch(X[k], U[k], sc.dt)
    zeros = np.zeros((K, n))
    return RunResult(
        scenario=sc,
        solver_name="hold",
        seed=0,
        times=sc.dt * np.arange(K + 1),
        states=X,
        controls=U,
        reference=np.zeros((K + 1, n, 4)),
        leader=sc.leader.states(K + 1),
        horizon=zeros.astype(int),
        priority=zeros.astype(int),
        cost=zeros,
        violation=zeros,
        solve_time=zeros,
        status=[["ok"] * n for _ in range(K)],
        fallback=[[None] * n for _ in range(K)],
        active=[[[] for _ in range(n)] for _ in range(K)],
        steps_done=K,
    )


def test_swarmpc_run_prints_the_line(tmp_path, monkeypatch, capsys):
    import swarmpc.commands.run_cmd as run_cmd

    monkeypatch.setattr(run_cmd, "simulate", hold_run)
    source = tmp_path / "wall.toml"
    source.write_text(HEADER + WALL)
    out = tmp_path / "out"
    assert main(["run", str(source), "--out", str(out), "--no-figures", "--quiet"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == [summary_line(read_summary(out), out)]
    assert "1 step through an obstacle" in lines[0] and lines[0].endswith("NOT CERTIFIED")
    assert not verify_result(out).passed


def test_verify_fails_on_the_same_numbers(wall_dir, capsys):
    s = read_summary(wall_dir)
    cert = verify_result(wall_dir)
    assert not cert.passed and cert.failed == ["clearance_continuous"]
    cont = cert.check("clearance_continuous")
    assert cont.detail["penetrating_steps"] == s["collisions"] == 1
    assert cont.worst == s["min_clearance_m"]
    assert cont.detail["deepest_penetration_m"] == s["deepest_penetration_m"]
    assert cert.check("clearance_sampled").detail["collisions"] == s["collisions_at_samples"]
    agreement = cert.check("summary_agreement")
    assert agreement.passed and cert.summary_agrees is True
    assert agreement.detail["fields"]["collisions"] == {"summary": 1, "verified": 1}
    assert agreement.detail["fields"]["certificate.certified"] == {
        "summary": False,
        "verified": False,
    }
    assert main(["verify", str(wall_dir)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  clearance along each step" in out and "1 steps through an obstacle" in out
    assert "PASS  summary.json agreement" in out


def test_summary_hiding_the_collision_fails_verify(wall_dir, capsys):
    def hide(summary):
        summary["collisions"] = 0
        summary["deepest_penetration_m"] = 0.0
        summary["min_clearance_m"] = summary["min_clearance_at_samples_m"]
        summary["certificate"]["certified"] = True
        summary["certificate"]["failed_checks"] = []

    edit_summary(wall_dir, hide)
    cert = verify_result(wall_dir)
    assert not cert.passed
    assert cert.failed == ["clearance_continuous", "summary_agreement"]
    agreement = cert.check("summary_agreement")
    assert sorted(agreement.detail["differing"]) == [
        "certificate.certified",
        "certificate.failed_checks",
        "collisions",
        "deepest_penetration_m",
        "min_clearance_m",
    ]
    assert "collisions 0 (verified 1)" in agreement.summary
    assert cert.summary_agrees is False
    assert main(["verify", str(wall_dir)]) == 1
    assert "FAIL  summary.json agreement" in capsys.readouterr().out


def test_tampered_summary_of_a_clean_flight_fails_only_the_agreement(clear_dir):
    assert verify_result(clear_dir).passed
    assert read_summary(clear_dir)["certificate"]["certified"] is True
    line = summary_line(read_summary(clear_dir), clear_dir)
    assert "0 steps through an obstacle" in line and line.endswith("; CERTIFIED")

    edit_summary(clear_dir, lambda s: s.update(collisions=3))
    cert = verify_result(clear_dir)
    assert cert.failed == ["summary_agreement"]
    assert cert.check("summary_agreement").detail["differing"] == ["collisions"]


@pytest.mark.parametrize(
    ("edit", "field", "shown"),
    [
        (lambda s: s.pop("collisions"), "collisions", "'missing'"),
        (lambda s: s["table5_violations"].update(total=2), "table5_violations", "2"),
        (
            lambda s: s.update(min_separation_along_steps_m=4.5),
            "min_separation_along_steps_m",
            "4.5",
        ),
        (lambda s: s.update(workspace_violations=1), "workspace_violations", "1"),
    ],
)
def test_every_summary_figure_is_compared(clear_dir, edit, field, shown):
    edit_summary(clear_dir, edit)
    check = verify_result(clear_dir).check("summary_agreement")
    assert not check.passed and check.detail["differing"] == [field]
    assert f"{field} {shown} (verified" in check.summary


def test_unreadable_summary_fails_and_no_summary_passes(clear_dir):
    (clear_dir / "summary.json").write_text("[1, 2]")
    check = verify_result(clear_dir).check("summary_agreement")
    assert not check.passed and "not a JSON object" in check.summary
    (clear_dir / "summary.json").unlink()
    cert = verify_result(clear_dir)
    assert cert.passed and cert.summary_agrees is None
    assert cert.check("summary_agreement").summary == "no summary.json to compare"

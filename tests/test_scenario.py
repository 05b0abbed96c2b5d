"""Tests of scenario files (swarmpc.framework.io.scenario) and ``swarmpc check`` / ``scenario``.

The expected numbers are the paper's Tables 2-8 (section 5) with the readings of the cells its
text extraction garbled (noted in ``paper.toml``), typed in here by hand.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re
import subprocess
import sys

import numpy as np
import pytest

from swarmpc.cli import main
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.scenario import (
    Scenario,
    dump_scenario,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    shipped_scenario_text,
    shipped_scenarios,
    summary,
)

PAPER = shipped_scenario_text("paper")


def _error(text: str, overrides: tuple[str, ...] = (), source: str = "t.toml") -> str:
    """The message of the ConfigurationError raised by parsing ``text``."""
    with pytest.raises(ConfigurationError) as info:
        parse_scenario(text, source, overrides)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


def _replace(old: str, new: str, count: int = 1) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, count)


# --------------------------------------------------------------------------- the paper


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario()


def test_shipped_list_has_paper():
    assert "paper" in shipped_scenarios()
    assert load_scenario("paper") == load_scenario(None)


def test_paper_header(paper):
    assert paper.name == "paper"
    assert paper.duration == 100.0
    assert paper.dt == 0.5
    assert paper.n_steps == 200
    assert paper.seed == 0
    assert paper.source == "paper"


def test_paper_uavs_table2(paper):
    assert paper.n_uav == 6
    assert paper.uav_names == ("UAV1", "UAV2", "UAV3", "UAV4", "UAV5", "UAV6")
    expected = [  # x, y, z, v, psi_deg
        (16, 110, 6, 8, 95),
        (16, 125, 8, 7, 96),
        (16, 100, 10, 8, 98),
        (4, 125, 10, 6, 95),
        (4, 100, 8, 12, 96),
        (4, 110, 6, 10, 98),
    ]
    X = paper.initial_states
    assert X.shape == (6, 6)
    for row, (x, y, z, v, psi) in zip(X, expected, strict=True):
        # model state order [x, y, v, psi (rad), z, lambda]
        assert row.tolist() == pytest.approx([x, y, v, np.deg2rad(psi), z, 0.0], abs=1e-12)
    assert X[4, 2] == 12.0
    assert X[4, 3] == pytest.approx(np.deg2rad(96.0), abs=1e-15)


def test_paper_leader_tables_2_3(paper):
    lead = paper.leader
    assert lead.initial.tolist() == pytest.approx([10, 110, 10, np.deg2rad(100), 10, 0])
    table3 = [
        (0, 24, -0.0833, 0),
        (24, 47, -0.3019, 0),
        (47, 50.5, -0.3019, 4),
        (50.5, 65.5, -2.5352, 0),
        (65.5, 69, -2.5352, -4),
        (69, 82.5, -2.5352, 0),
        (82.5, 86, -2.5352, -4),
        (86, 100, -1.0714, 0),
    ]
    assert len(lead.segments) == len(table3)
    for seg, (a, b, yaw, climb) in zip(lead.segments, table3, strict=True):
        assert (seg.t_start, seg.t_end, seg.v, seg.climb_rate) == (a, b, 10.0, climb)
        assert seg.yaw_rate == pytest.approx(math.radians(yaw), abs=1e-15)
    # the climb of [47, 50.5) s takes the leader to z = 24 m (Table 3 integrated from z = 10 m)
    assert lead.state_at(50.5)[4] == pytest.approx(24.0)


def test_paper_formation_table4(paper):
    phases = paper.formation.phases
    assert [(p.shape, p.t_start, p.t_end) for p in phases] == [
        ("hexagon", 0.0, 15.0),
        ("triangle", 15.0, 100.0),
    ]
    assert phases[0].offsets.tolist() == [
        [15, 0, 0],
        [7.5, 13, 4],
        [-7.5, 13, 4],
        [7.5, -13, -4],
        [-7.5, -13, -4],
        [-15, 0, 0],
    ]
    assert phases[1].offsets.tolist() == [
        [15, 0, 0],
        [3.75, 6.5, 4],
        [-3.75, 6.5, 4],
        [7.5, -13, -4],
        [-7.5, -13, -4],
        [-7.5, 0, 0],
    ]


def test_paper_obstacles_table6(paper):
    obs = paper.obstacles
    assert len(obs) == 8
    kinds = [o.kind for o in obs]
    assert kinds.count("cylinder") == 6
    assert kinds.count("hemisphere") == 1
    assert kinds.count("sphere") == 1
    by_name = {o.name: o for o in obs}
    assert math.isinf(by_name["thunderstorm area 1"].height)
    assert math.isinf(by_name["thunderstorm area 2"].height)
    assert by_name["thunderstorm area 2"].radius == 23.0
    m2 = by_name["mountain area 2"]
    assert (m2.x, m2.y, m2.radius, m2.height) == (615.0, 60.0, 45.0, 30.0)
    j1 = by_name["jungle area 1"]
    assert (j1.x, j1.y, j1.radius, j1.height) == (28.0, 115.0, 44.0, 6.0)
    hemi = by_name["air defence area"]
    assert (hemi.kind, hemi.x, hemi.y, hemi.z, hemi.radius) == ("hemisphere", 565, 160, 0, 90)
    sph = by_name["early warning area"]
    assert (sph.kind, sph.x, sph.y, sph.z, sph.radius) == ("sphere", 695, 305, 63, 60)


def test_paper_model_tables_5_7(paper):
    m = paper.model
    assert (m.beta_v, m.beta_psi, m.beta_z, m.beta_lambda) == (1.0, 0.75, 1.0, 0.3)
    assert (m.v_min, m.v_max, m.lambda_min, m.lambda_max) == (5.0, 15.0, -5.0, 5.0)
    assert m.dv_max == 4.0 and m.dlambda_max == 4.0
    assert m.dpsi_max == pytest.approx(math.radians(10.0))
    assert m.psi_max == pytest.approx(2 * math.pi)
    assert m.enforce_yaw_bounds is False


def test_paper_mpc_tables_7_8(paper):
    s = paper.mpc
    assert s.horizon_long == 6
    assert s.horizon_short == 4  # departs from the paper's 3 (documented in paper.toml)
    assert s.control_horizon == 3
    assert s.q_xy == (0.1, 0.1, 15.0) and s.q_xy_terminal == (0.1, 0.1, 15.0)
    assert s.q_z == 0.1 and s.q_z_terminal == 0.1
    assert s.r_xy == (0.001, 0.001) and s.r_z == 0.001
    assert (s.r_obs_xy, s.r_obs_z, s.r_uav_xy, s.r_uav_z) == (15.0, 0.1, 10.0, 20.0)
    assert (s.delta_h, s.delta_lambda_max) == (0.48, 4.0)
    assert (s.protection_radius, s.detection_distance) == (2.0, 105.0)
    assert s.uav_activation_distance is None
    assert s == MPCSettings()  # the shipped file writes out the defaults


def test_paper_toml_documents_the_departure():
    text = PAPER
    assert "horizon_short = 4" in text
    assert "mpc.horizon_short=3" in text
    for table in range(2, 9):
        assert f"Table {table}" in text


def test_paper_solver(paper):
    assert paper.solver_name == "apcmpio"
    assert paper.solver_options == {}


def test_summary(paper):
    text = summary(paper)
    assert "paper" in text
    assert "6 cylinder, 1 hemisphere, 1 sphere" in text
    assert "200 steps" in text and "dt = 0.5 s" in text
    assert "apcmpio" in text
    assert "hexagon" in text and "triangle" in text
    assert "UAV1" in text
    assert "safety 18 (9 s)" in text  # 9 s of look-ahead at dt = 0.5 s
    fast = dataclasses.replace(paper, dt=0.25)
    assert "safety 36 (9 s)" in summary(fast)


def test_pickle(paper):
    clone = pickle.loads(pickle.dumps(paper))
    assert clone == paper
    np.testing.assert_array_equal(clone.leader.states(201), paper.leader.states(201))


# --------------------------------------------------------------------------- round trip


def test_round_trip(paper, tmp_path):
    text = dump_scenario(paper)
    assert "height_m = inf" in text
    assert "x_m = 16.0" in text  # floats written as floats
    f = tmp_path / "dumped.toml"
    f.write_text(text)
    again = load_scenario(f)
    assert scenario_to_dict(again) == scenario_to_dict(paper)
    assert again == paper
    assert dump_scenario(again) == text
    assert dump_scenario(parse_scenario(dump_scenario(again))) == text


def test_round_trip_with_awkward_values():
    s = parse_scenario(
        PAPER,
        overrides=[
            "uavs[0].psi_deg=95.123456789",
            "leader.segments[1].yaw_rate_degps=-0.30190001",
            "mpc.uav_activation_distance=4",
            'solver.options={population = 30, tag = "x y", nested = {a = [1, 2]}}',
            "model.dpsi_max_degps=7.3",
        ],
    )
    text = dump_scenario(s)
    s2 = parse_scenario(text)
    assert scenario_to_dict(s2) == scenario_to_dict(s)
    assert dump_scenario(s2) == text
    assert s2.mpc.uav_activation_distance == 4.0
    assert s2.solver_options == {"population": 30, "tag": "x y", "nested": {"a": [1, 2]}}


def test_round_trip_without_obstacles():
    text = re.sub(r"\[\[obstacles\]\].*?(?=\n# MPC)", "", PAPER, flags=re.S)
    s = parse_scenario(text)
    assert s.obstacles == ()
    assert parse_scenario(dump_scenario(s)) == s


# --------------------------------------------------------------------------- errors


def test_negative_radius():
    msg = _error(_replace("radius_m = 41.0", "radius_m = -41.0"), source="paper.toml")
    assert msg == "paper.toml: obstacles[2].radius_m: must be > 0, got -41.0"


def test_unknown_section():
    msg = _error(PAPER + "\n[mcp]\nhorizon_short = 3\n")
    assert msg.startswith("t.toml: mcp: unknown section")
    assert "did you mean 'mpc'" in msg
    assert "allowed:" in msg


def test_unknown_mpc_key():
    msg = _error(_replace("horizon_short = 4", "horizon_shrt = 4"))
    assert msg.startswith("t.toml: mpc.horizon_shrt: unknown key")
    assert "did you mean 'horizon_short'" in msg


def test_unknown_key_in_uav():
    msg = _error(_replace("lambda_mps = 0.0\n\n[[uavs]]", "lamda_mps = 0.0\n\n[[uavs]]"))
    assert "uavs[0].lamda_mps" in msg and "did you mean 'lambda_mps'" in msg


def test_wrong_type_string_for_number():
    msg = _error(_replace("dt_s = 0.5", 'dt_s = "0.5"'))
    assert msg.startswith("t.toml: scenario.dt_s: must be a finite number > 0")
    assert "'0.5'" in msg and "string" in msg


def test_wrong_types_in_mpc():
    msg = _error(_replace("horizon_long = 6", "horizon_long = 6.0"))
    assert "mpc.horizon_long: must be an integer, got 6.0 (a float)" in msg
    msg = _error(_replace("ray_only = true", "ray_only = 1"))
    assert "mpc.ray_only: must be true or false, got 1 (an integer)" in msg
    msg = _error(_replace("q_z = 0.1", 'q_z = "0.1"'))
    assert "mpc.q_z: must be a finite number" in msg
    msg = _error(_replace("q_xy = [0.1, 0.1, 15.0]", "q_xy = [0.1, 15.0]"))
    assert "mpc.q_xy: must be an array of 3" in msg
    msg = _error(_replace('decoupling = "auto"', 'decoupling = "coupeld"'))
    assert "mpc.decoupling: must be one of 'auto', 'semi', 'coupled'" in msg
    assert "did you mean 'coupled'" in msg


def test_mpc_range_error_keeps_path():
    msg = _error(_replace("control_horizon = 3", "control_horizon = 9"))
    assert msg.startswith("t.toml: mpc.control_horizon: must not exceed")


def test_nan_rejected():
    msg = _error(_replace("x_m = 16.0", "x_m = nan"))
    assert msg.startswith("t.toml: uavs[0].x_m:") and "nan" in msg
    msg = _error(_replace("delta_h = 0.48", "delta_h = nan"))
    assert "mpc.delta_h" in msg and "nan" in msg


def test_inf_only_for_cylinder_height():
    msg = _error(_replace("radius_m = 44.0", "radius_m = inf"))
    assert "obstacles[0].radius_m" in msg
    msg = _error(_replace("x_m = 16.0", "x_m = inf"))
    assert "uavs[0].x_m: must be a finite number, got inf" in msg
    assert math.isinf(
        parse_scenario(PAPER, overrides=["obstacles[1].height_m=inf"]).obstacles[1].height
    )


def test_missing_key():
    msg = _error(_replace("z_m = 6.0\n", ""))
    assert msg.startswith("t.toml: uavs[0].z_m: missing required key")
    msg = _error(_replace("dt_s = 0.5\n", ""))
    assert msg.startswith("t.toml: scenario.dt_s: missing required key")
    msg = _error(re.sub(r"\[\[uavs\]\].*?(?=\n# Formation)", "", PAPER, flags=re.S))
    assert msg.startswith("t.toml: uavs: missing required")


def test_formation_wrong_number_of_slots():
    msg = _error(_replace("  [-15.0, 0.0, 0.0],\n", ""))
    assert msg.startswith("t.toml: formation[0].offsets_m: must have one [x, y, z] row per UAV")
    assert "6" in msg and "5 rows" in msg
    msg = _error(_replace("  [-15.0, 0.0, 0.0],", "  [-15.0, 0.0],"))
    assert "formation[0].offsets_m[5]" in msg


def test_formation_does_not_cover_the_run():
    msg = _error(_replace("t_end_s = 100.0\nshape", "t_end_s = 90.0\nshape"))
    assert msg.startswith("t.toml: formation[1].t_end_s:") and "cover" in msg
    msg = _error(_replace("t_start_s = 15.0", "t_start_s = 16.0"))
    assert msg.startswith("t.toml: formation[1].t_start_s:") and "gap" in msg


def test_leader_segments_do_not_cover_the_run():
    msg = _error(_replace("t_start_s = 86.0\nt_end_s = 100.0", "t_start_s = 86.0\nt_end_s = 99.0"))
    assert msg.startswith("t.toml: leader.segments[7].t_end_s:") and "cover" in msg
    msg = _error(_replace("t_start_s = 24.0", "t_start_s = 23.0"))
    assert msg.startswith("t.toml: leader.segments[1].t_start_s:") and "overlap" in msg
    msg = _error(_replace("t_start_s = 0.0\nt_end_s = 24.0", "t_start_s = 1.0\nt_end_s = 24.0"))
    assert msg.startswith("t.toml: leader.segments[0].t_start_s:")


def test_duration_not_a_multiple_of_dt():
    msg = _error(_replace("duration_s = 100.0", "duration_s = 100.2"))
    assert msg.startswith("t.toml: scenario.duration_s: must be a multiple of dt_s")
    # within 1e-9 is accepted (0.1 is not exact in binary)
    s = parse_scenario(PAPER, overrides=["scenario.dt_s=0.1"])
    assert s.n_steps == 1000


def test_unknown_obstacle_kind_lists_known():
    msg = _error(_replace('kind = "sphere"', 'kind = "spher"'))
    assert msg.startswith("t.toml: obstacles[7].kind: unknown obstacle kind 'spher'")
    assert "did you mean 'sphere'" in msg
    assert "cylinder, hemisphere, sphere" in msg


def test_unknown_solver_lists_known():
    msg = _error(_replace('name = "apcmpio"', 'name = "apcmpo"'))
    assert msg.startswith("t.toml: solver.name: unknown solver 'apcmpo'")
    assert "apcmpio" in msg and "ipopt" in msg


def test_unknown_model_kind():
    msg = _error(_replace('kind = "semi_decoupled"', 'kind = "coupled"'))
    assert msg.startswith("t.toml: model.kind: unknown model kind 'coupled'")
    assert "semi_decoupled" in msg


def test_model_errors_are_prefixed():
    msg = _error(_replace("v_min_mps = 5.0", "v_min_mps = 20.0"))
    assert msg.startswith("t.toml: model.v_min_mps:")


def test_uav_speed_outside_model_bounds():
    msg = _error(_replace("v_mps = 12.0", "v_mps = 16.0"))
    assert msg.startswith("t.toml: uavs[4].v_mps: must be inside the model's speed bounds")


def test_duplicate_names():
    msg = _error(_replace('name = "UAV2"', 'name = "UAV1"'))
    assert msg.startswith("t.toml: uavs[1].name: duplicate UAV name 'UAV1'")
    msg = _error(_replace('name = "jungle area 2"', 'name = "jungle area 1"'))
    assert msg.startswith("t.toml: obstacles[1].name: duplicate obstacle name")


def test_leader_speed_must_match_first_segment():
    msg = _error(_replace("v_mps = 10.0\npsi_deg = 100.0", "v_mps = 9.0\npsi_deg = 100.0"))
    assert msg.startswith("t.toml: leader.v_mps: must equal the first segment's v_mps")


def test_solver_options_must_be_a_table():
    msg = _error(PAPER.replace("[solver.options]\n", "options = 3\n"))
    assert msg.startswith("t.toml: solver.options: must be a table")


def test_toml_syntax_error_names_file_and_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('[scenario]\nname = "x"\nduration_s = = 3\n')
    with pytest.raises(ConfigurationError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert msg.startswith(f"{f}: invalid TOML:") and "line 3" in msg


def test_missing_file_and_unknown_shipped_name(tmp_path):
    with pytest.raises(ConfigurationError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ConfigurationError) as info:
        load_scenario("papr")
    assert "no shipped scenario named 'papr'" in str(info.value)
    assert "did you mean 'paper'" in str(info.value)
    assert "allowed: crossing, paper" in str(info.value)


# --------------------------------------------------------------------------- overrides


def test_overrides_valid():
    s = load_scenario(
        "paper",
        [
            "mpc.horizon_short=3",
            "solver.name=ipopt",
            "obstacles[2].radius_m=50",
            "mpc.q_xy=[1, 2, 3]",
            "scenario.seed=7",
            "mpc.decoupling=coupled",
            "solver.options.population=30",
        ],
    )
    assert s.mpc.horizon_short == 3
    assert s.solver_name == "ipopt"
    assert s.obstacles[2].radius == 50.0
    assert s.mpc.q_xy == (1.0, 2.0, 3.0)
    assert s.seed == 7
    assert s.mpc.decoupling == "coupled"
    assert s.solver_options == {"population": 30}
    assert load_scenario("paper", ['solver.name="pso"']).solver_name == "pso"


def test_override_bad_keys():
    with pytest.raises(ConfigurationError) as info:
        load_scenario("paper", ["mpc.horizon_shrt=3"])
    msg = str(info.value)
    assert msg.startswith("--set: mpc.horizon_shrt: unknown key")
    assert "did you mean 'horizon_short'" in msg
    with pytest.raises(ConfigurationError, match=r"obstacles\[20\]\.radius_m: bad override key"):
        load_scenario("paper", ["obstacles[20].radius_m=3"])
    with pytest.raises(ConfigurationError, match=r"mpc\.\.x: bad override key"):
        load_scenario("paper", ["mpc..x=3"])
    with pytest.raises(ConfigurationError, match="KEY=VALUE"):
        load_scenario("paper", ["mpc.horizon_short"])
    with pytest.raises(ConfigurationError, match=r"mpc\.horizon_short\.x: bad override key"):
        load_scenario("paper", ["mpc.horizon_short.x=1"])
    with pytest.raises(ConfigurationError, match=r"foo\[0\]: bad override key"):
        load_scenario("paper", ["foo[0]=1"])


def test_override_bad_value_names_the_key():
    with pytest.raises(ConfigurationError) as info:
        load_scenario("paper", ["mpc.horizon_short=0"])
    assert str(info.value).startswith("--set: mpc.horizon_short: must be an integer >= 1")
    with pytest.raises(ConfigurationError) as info:
        load_scenario("paper", ["obstacles[2].radius_m=-5"])
    assert str(info.value) == "--set: obstacles[2].radius_m: must be > 0, got -5.0"


# --------------------------------------------------------------------------- CLI


def test_cli_check_default(capsys):
    assert main(["check"]) == 0
    out = capsys.readouterr().out
    assert "paper" in out and "6 cylinder, 1 hemisphere, 1 sphere" in out


def test_cli_check_with_set(capsys):
    assert main(["check", "paper", "--set", "mpc.horizon_short=3"]) == 0
    assert "/ 3 (short)" in capsys.readouterr().out


def _show_paper(capsys) -> str:
    assert main(["scenario", "show", "paper"]) == 0
    out = capsys.readouterr().out
    assert out == PAPER  # verbatim, comments included
    return out


def test_cli_show_of_a_file_points_to_check(capsys, tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(PAPER)
    assert main(["scenario", "show", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "scenario show" in err[0] and f"swarmpc check {f}" in err[0] and "paper" in err[0]


def test_cli_show_edit_check_negative_radius(capsys, tmp_path):
    text = _show_paper(capsys)
    f = tmp_path / "paper.toml"
    f.write_text(text.replace("radius_m = 41.0", "radius_m = -41.0"))
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert "obstacles[2].radius_m" in lines[0] and "-41.0" in lines[0]
    assert str(f) in lines[0]


def test_cli_show_edit_check_unknown_section(capsys, tmp_path):
    text = _show_paper(capsys)
    f = tmp_path / "s.toml"
    f.write_text(text + "\n[mcp]\nhorizon_short = 3\n")
    assert main(["check", str(f)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1
    assert "mcp" in lines[0] and "did you mean 'mpc'" in lines[0]


def test_cli_show_copy_checks_ok(capsys, tmp_path):
    f = tmp_path / "copy.toml"
    f.write_text(_show_paper(capsys))
    assert main(["check", str(f)]) == 0
    assert "6 cylinder" in capsys.readouterr().out


def test_cli_scenario_list(capsys):
    assert main(["scenario", "list"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^paper\s+Liao", out, flags=re.M)


def test_console_script_exit_code_2(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(PAPER.replace("radius_m = 41.0", "radius_m = -41.0"))
    proc = subprocess.run(
        [sys.executable, "-m", "swarmpc", "check", str(f)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "obstacles[2].radius_m" in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-m", "swarmpc", "check", "--set", "mpc.horizon_shrt=3"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "horizon_short" in proc.stderr

"""A UAV that starts inside an obstacle, or two UAVs whose protection zones overlap at the
start, is a scenario error (named, exit 2), not a flight."""

from __future__ import annotations

import pytest

from swarmpc.cli import main
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario

ONE_UAV = """
[scenario]
name = "start-inside"
duration_s = 5
dt_s = 0.5

[leader]
x_m = 0
y_m = 0
z_m = 15
v_mps = 8
psi_deg = 0

[[leader.segments]]
t_start_s = 0
t_end_s = 5
v_mps = 8
yaw_rate_degps = 0
climb_rate_mps = 0

[[uavs]]
name = "A"
x_m = 0
y_m = 0
z_m = 15
v_mps = 8
psi_deg = 0

[[formation]]
t_start_s = 0
t_end_s = 5
shape = "one"
offsets_m = [[0, 0, 0]]
"""


def _course(tmp_path, obstacle: str):
    path = tmp_path / "course.toml"
    path.write_text(ONE_UAV + "\n[[obstacles]]\n" + obstacle)
    return path


def test_a_start_inside_a_sphere_is_refused_with_its_depth(tmp_path):
    # the UAV is 1 m from the centre of a 3 m sphere: 2 m inside
    path = _course(tmp_path, 'kind = "sphere"\nname = "ball"\nx_m = 0\ny_m = 1\nz_m = 15\n'
                   "radius_m = 3\n")  # fmt: skip
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(path)
    assert exc.value.path == "uavs[0]"
    assert "A starts 2 m inside obstacle 'ball' (obstacles[0])" in str(exc.value)


def test_a_moving_obstacle_is_judged_where_it_is_at_the_start(tmp_path):
    # at t = 0 the sphere is around the UAV; it would be 40 m away after 5 s
    inside = 'kind = "sphere"\nname = "mover"\nx_m = 0\ny_m = 0\nz_m = 15\nradius_m = 4\n'
    with pytest.raises(ConfigurationError, match="A starts 4 m inside obstacle 'mover'"):
        load_scenario(_course(tmp_path, inside + "velocity_mps = [8, 0, 0]\n"))
    # the same sphere 10 m away is no error
    load_scenario(_course(tmp_path, inside.replace("x_m = 0", "x_m = 10")))


def test_a_start_on_a_face_is_allowed_as_in_the_paper():
    """Table 2 puts UAV1 and UAV6 at z = 6 m, on the top face of the 6 m jungle area 1."""
    sc = load_scenario(None)
    pos, _ = sc.model.kinematics(sc.initial_states)
    assert min(float(o.signed_distance(pos).min()) for o in sc.obstacles) == pytest.approx(
        0.0, abs=1e-6
    )


def test_cli_names_the_uav_and_exits_2(capsys):
    assert main(["check", "--set", "uavs[0].z_m=3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "uavs[0]: UAV1 starts 3 m inside obstacle 'jungle area 1'" in err[0]
    assert main(["run", "--set", "uavs[0].z_m=3", "--no-figures"]) == 2


def _two_uavs(tmp_path, gap: float, extra: str = ""):
    second = ONE_UAV.split("[[formation]]")[0].split("[[uavs]]")[1]
    second = second.replace('name = "A"', 'name = "B"').replace("x_m = 0", f"x_m = {gap}")
    text = ONE_UAV.replace("[[formation]]", "[[uavs]]" + second + "[[formation]]")
    text = text.replace("offsets_m = [[0, 0, 0]]", f"offsets_m = [[0, 0, 0], [{gap}, 0, 0]]")
    path = tmp_path / "pair.toml"
    path.write_text(text + extra)
    return path


def test_two_uavs_closer_than_twice_the_protection_radius_are_refused(tmp_path):
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(_two_uavs(tmp_path, 3.0))
    assert exc.value.path == "uavs[1]"
    assert "B starts 3 m from A (uavs[0]), closer than 2 R^p = 4 m" in str(exc.value)
    assert "mpc.protection_radius = 2 m" in str(exc.value)
    # exactly 2 R^p apart is allowed (the protection spheres touch)
    assert load_scenario(_two_uavs(tmp_path, 4.0)).uav_names == ("A", "B")
    # the rule follows the configured radius
    with pytest.raises(ConfigurationError, match="closer than 2 R.p = 5 m"):
        load_scenario(_two_uavs(tmp_path, 4.0, "\n[mpc]\nprotection_radius = 2.5\n"))


def test_cli_refuses_overlapping_starts_with_exit_2(capsys):
    # the paper's closest pair, UAV5 and UAV6, starts 10.2 m apart: R^p = 10 m overlaps them
    assert main(["check", "--set", "mpc.protection_radius=10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "uavs[5]: UAV6 starts 10.2 m from UAV5 (uavs[4]), closer than 2 R^p = 20 m" in err[0]

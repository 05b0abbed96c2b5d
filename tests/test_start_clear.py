"""A UAV that starts inside an obstacle is a scenario error (named, exit 2), not a flight."""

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

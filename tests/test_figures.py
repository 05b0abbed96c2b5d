"""Tests of the figures of a result directory (swarmpc.framework.analysis.figures).

A small synthetic result directory is written here (3 UAVs flying straight along +x for 10 s
at dt = 0.5 s, past a cylinder, a hemisphere and a sphere); expected values are hand-worked.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from swarmpc.framework.analysis.figures import (  # noqa: E402
    FIGURES,
    TRAJECTORY_COLUMNS,
    ObstacleSpec,
    along_track_distance,
    closest_approach,
    draw_figures,
    finite_difference,
    load_result,
    plot_rates,
    plot_section_view,
)
from swarmpc.framework.core.errors import ConfigurationError  # noqa: E402

DT = 0.5
K = 20  # 10 s
SPEED = 10.0
OFFSETS_Y = (-10.0, 0.0, 10.0)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SCENARIO_TOML = """
[scenario]
name = "synthetic"
duration_s = 10.0
dt_s = 0.5

[model]
kind = "semi_decoupled"
v_min_mps = 5.0
v_max_mps = 15.0
lambda_min_mps = -5.0
lambda_max_mps = 5.0
dv_max_mps2 = 4.0
dpsi_max_degps = 10.0
dlambda_max_mps2 = 4.0

[leader]
x_m = 0.0
y_m = 0.0
z_m = 10.0
v_mps = 10.0
psi_deg = 90.0

[[uavs]]
name = "UAV1"
x_m = 0.0
y_m = -10.0
z_m = 10.0
v_mps = 10.0
psi_deg = 90.0

[[uavs]]
name = "UAV2"
x_m = 0.0
y_m = 0.0
z_m = 10.0
v_mps = 10.0
psi_deg = 90.0

[[uavs]]
name = "UAV3"
x_m = 0.0
y_m = 10.0
z_m = 10.0
v_mps = 10.0
psi_deg = 90.0

[[formation]]
t_start_s = 0.0
t_end_s = 5.0
shape = "line"
offsets_m = [[0.0, -10.0, 0.0], [0.0, 0.0, 0.0], [0.0, 10.0, 0.0]]

[[formation]]
t_start_s = 5.0
t_end_s = 10.0
shape = "triangle"
offsets_m = [[-5.0, -10.0, 0.0], [5.0, 0.0, 0.0], [-5.0, 10.0, 0.0]]

[[obstacles]]
kind = "cylinder"
name = "jungle"
x_m = 50.0
y_m = 0.0
radius_m = 10.0
height_m = 30.0

[[obstacles]]
kind = "cylinder"
name = "thunderstorm"
x_m = 60.0
y_m = 40.0
radius_m = 8.0
height_m = inf

[[obstacles]]
kind = "hemisphere"
name = "air defence"
x_m = 80.0
y_m = 5.0
z_m = 0.0
radius_m = 15.0

[[obstacles]]
kind = "sphere"
name = "early warning"
x_m = 25.0
y_m = -5.0
z_m = 12.0
radius_m = 8.0

[mpc]
protection_radius = 2.0
horizon_long = 6
horizon_short = 4
"""


def _write_csv(path: Path, header: list[str], rows: list[list[object]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)


@pytest.fixture()
def result_dir(tmp_path: Path) -> Path:
    """A result directory with trajectory.csv, leader.csv and scenario.toml."""
    rng = np.random.default_rng(0)
    traj, lead = [], []
    for k in range(K + 1):
        t = k * DT
        x = SPEED * t
        lead.append([t, x, 0.0, 10.0, SPEED, math.pi / 2, 0.0])
        for i, y0 in enumerate(OFFSETS_Y):
            z = 10.0 + 0.2 * i * t
            row: list[object] = [t, f"UAV{i + 1}", x + 0.3 * i, y0, z, SPEED, math.pi / 2]
            row += [0.2 * i, SPEED, math.pi / 2, z + 0.1]  # lambda, v_cmd, psi_cmd, z_cmd
            row += [x, y0 + 0.5, 10.0, math.pi / 2]  # x_ref, y_ref, z_ref, psi_ref
            horizon = 4 if 3.0 <= t <= 6.0 else 6
            row += [horizon, i + 1, "apcmpio", "ok", 1.5, 0.0, float(rng.uniform(0.01, 0.2))]
            if k == K:
                row[8:11] = ["", "", ""]
                row[15:] = [""] * 7
            traj.append(row)
    _write_csv(tmp_path / "trajectory.csv", TRAJECTORY_COLUMNS, traj)
    _write_csv(tmp_path / "leader.csv", ["t", "x", "y", "z", "v", "psi", "lambda"], lead)
    (tmp_path / "scenario.toml").write_text(SCENARIO_TOML, encoding="utf-8")
    return tmp_path


def test_load_result(result_dir: Path) -> None:
    res = load_result(result_dir)
    assert [tr.name for tr in res.uavs] == ["UAV1", "UAV2", "UAV3"]
    uav = res.uavs[1]
    assert len(uav.t) == K + 1
    np.testing.assert_allclose(uav.t, DT * np.arange(K + 1))
    assert math.isnan(uav["v_cmd"][-1]) and math.isnan(uav["solve_time_s"][-1])
    assert uav["solver"][0] == "apcmpio" and uav["solver"][-1] == ""
    assert res.solver == "apcmpio"
    sc = res.scenario
    assert sc.dt == DT and sc.change_times == (5.0,)
    assert sc.limits.dpsi_max == pytest.approx(math.radians(10.0))
    assert (sc.horizon_long, sc.horizon_short) == (6, 4)
    kinds = {o.name: (o.kind, o.height) for o in sc.obstacles}
    assert kinds["thunderstorm"] == ("cylinder", math.inf)
    assert kinds["jungle"] == ("cylinder", 30.0)


def test_missing_file_is_a_configuration_error(result_dir: Path) -> None:
    (result_dir / "leader.csv").unlink()
    with pytest.raises(ConfigurationError, match="leader.csv"):
        load_result(result_dir)


def test_finite_difference_hand_case() -> None:
    t = np.array([0.0, 0.5, 1.0, 1.5])
    v = np.array([5.0, 6.0, 5.5, 5.5])
    tk, rate = finite_difference(t, v)
    np.testing.assert_allclose(tk, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(rate, [2.0, -1.0, 0.0])


def test_yaw_rate_in_degrees(result_dir: Path) -> None:
    res = load_result(result_dir)
    fig = plot_rates(res)
    # the synthetic UAVs fly at constant yaw, speed and climb rate: rates 0, 0, 0.2 i
    dpsi = fig.axes[1].get_lines()[0].get_ydata()
    dlam = fig.axes[2].get_lines()[2].get_ydata()
    np.testing.assert_allclose(dpsi, 0.0)
    np.testing.assert_allclose(dlam, 0.0)
    t, rate = finite_difference(np.array([0.0, 0.5, 1.0]), np.degrees([0.0, 0.05, 0.15]))
    np.testing.assert_allclose(rate, np.degrees([0.1, 0.2]))


def test_along_track_and_closest_approach() -> None:
    x = np.linspace(0.0, 100.0, 21)
    y = np.zeros_like(x)
    s = along_track_distance(x, y)
    np.testing.assert_allclose(s, x)
    cyl = ObstacleSpec(kind="cylinder", name="c", x=50.0, y=0.0, radius=10.0, height=30.0)
    assert closest_approach(s, x, y, cyl) == pytest.approx((50.0, 0.0), abs=1.0)
    far = ObstacleSpec(kind="sphere", name="f", x=30.0, y=40.0, z=5.0, radius=10.0)
    assert closest_approach(s, x, y, far) == pytest.approx((30.0, 40.0), abs=1.0)


def test_section_view_shows_obstacles_along_the_corridor(result_dir: Path) -> None:
    fig = plot_section_view(load_result(result_dir))
    names = {t.get_text() for t in fig.axes[0].texts}
    # the swarm spans +-10 m around the leader (y = 0): the thunderstorm at y = 40 is off it
    assert names == {"jungle", "air defence", "early warning"}
    assert len(fig.axes[0].collections) == 3


def test_draw_figures_png(result_dir: Path) -> None:
    paths = draw_figures(result_dir)
    assert [p.name for p in paths] == [f"{name}.png" for name in FIGURES]
    assert len(paths) == 8
    for path in paths:
        assert path.parent == result_dir / "figures"
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC, path
        assert len(data) > 10_000, path


def test_draw_figures_svg(result_dir: Path) -> None:
    paths = draw_figures(result_dir, formats=("png", "svg"))
    assert len(paths) == 2 * len(FIGURES)
    svgs = [p for p in paths if p.suffix == ".svg"]
    assert len(svgs) == len(FIGURES)
    for path in svgs:
        assert b"<svg" in path.read_bytes()[:2000]


def test_unknown_format(result_dir: Path) -> None:
    with pytest.raises(ConfigurationError, match="format"):
        draw_figures(result_dir, formats=("bmp",))

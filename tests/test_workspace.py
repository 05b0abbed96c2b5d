"""``[workspace]``: parsing, errors, round trip, the ``workspace`` check of ``swarmpc verify``,
its figures in ``summary.json``, and the drawing of the bounds."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_honest_counts import HEADER
from test_verify import straight_flight_dir

from swarmpc.cli import main
from swarmpc.framework.analysis.verify import verify_result
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import (
    dump_scenario,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    summary,
)
from swarmpc.framework.mission.workspace import KEYS, UNBOUNDED, Workspace


def flight(tmp_path, name, *, z=10.0, lam=0.0, workspace=""):
    """Two UAVs under hold controls (eq. 3): A at altitude ``z`` climbing at ``lam`` m/s and
    flying +y at 15 m/s (samples y = 0, 7.5, 15 m at t = 0, 0.5, 1 s), B 30 m to its side."""
    text = HEADER.replace(
        'name = "A"\nx_m = 0.0\ny_m = 0.0\nz_m = 10.0',
        f'name = "A"\nx_m = 0.0\ny_m = 0.0\nz_m = {z!r}\nlambda_mps = {lam!r}',
    )
    assert text != HEADER
    return straight_flight_dir(tmp_path / name, text + workspace)


def summary_of(directory):
    return json.loads((directory / "summary.json").read_text())


# --------------------------------------------------------------------------- scenario


def test_paper_has_no_workspace():
    sc = load_scenario(None)
    assert sc.workspace == UNBOUNDED and not sc.workspace.bounded
    assert "workspace" not in scenario_to_dict(sc)
    assert "[workspace]" not in dump_scenario(sc)
    assert "workspace" not in summary(sc)


def test_set_ground_and_round_trip():
    sc = load_scenario(None, ["workspace.z_min_m=0"])
    assert sc.workspace == Workspace(z_min=0.0)
    assert scenario_to_dict(sc)["workspace"] == {"z_min_m": 0.0}  # only the finite side
    text = dump_scenario(sc)
    assert "[workspace]\nz_min_m = 0.0\n" in text
    back = parse_scenario(text)
    assert back == sc and back.workspace == sc.workspace
    assert "workspace  z >= 0 m" in summary(sc)


def test_full_box():
    box = [
        "workspace.x_min_m=-100",
        "workspace.x_max_m=900",
        "workspace.y_min_m=-50",
        "workspace.y_max_m=400",
        "workspace.z_min_m=-10",
        "workspace.z_max_m=120",
    ]
    sc = load_scenario(None, box)
    np.testing.assert_array_equal(sc.workspace.row(), [-100, 900, -50, 400, -10, 120])
    assert list(scenario_to_dict(sc)["workspace"]) == list(KEYS)
    assert parse_scenario(dump_scenario(sc)).workspace == sc.workspace
    assert sc.workspace.describe() == "-100 <= x <= 900 m, -50 <= y <= 400 m, -10 <= z <= 120 m"


@pytest.mark.parametrize(
    ("override", "path", "needle"),
    [
        ("workspace.z_mni_m=0", "workspace.z_mni_m", "did you mean 'z_min_m'?"),
        ("workspace.ground=0", "workspace.ground", "allowed: x_min_m, x_max_m"),
        ('workspace.z_min_m="low"', "workspace.z_min_m", "must be a finite number"),
        ("workspace.z_min_m=true", "workspace.z_min_m", "must be a finite number"),
        ("workspace.z_min_m=nan", "workspace.z_min_m", "NaN is not allowed"),
        ("workspace.z_max_m=inf", "workspace.z_max_m", "must be a finite number"),
        ("workspace.x_max_m=1e9", "workspace.x_max_m", "sanity bound"),
        ("workspace=3", "workspace", "must be a table"),
        # UAV1 and UAV6 start at z = 6 m, UAV3 and UAV4 at 10 m (Table 2)
        ("workspace.z_min_m=7", "workspace.z_min_m", "must be <= 6 (UAV1 starts at z = 6 m"),
        ("workspace.z_max_m=9", "workspace.z_max_m", "must be >= 10 (UAV3 starts at z = 10 m"),
    ],
)
def test_bad_workspace_names_the_key(override, path, needle):
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(None, [override])
    assert exc.value.path == path and exc.value.source == "--set"
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_max_must_exceed_min():
    with pytest.raises(ConfigurationError) as exc:
        load_scenario(None, ["workspace.x_min_m=-10", "workspace.x_max_m=-20"])
    assert exc.value.path == "workspace.x_max_m"
    assert "must be > x_min_m = -10.0, got -20.0" in str(exc.value)


def test_bad_workspace_in_a_file(tmp_path):
    path = tmp_path / "ws.toml"
    path.write_text(HEADER + "\n[workspace]\nz_min_m = 11.0\n")
    with pytest.raises(ConfigurationError, match=r"ws\.toml: workspace\.z_min_m: must be <= 10"):
        load_scenario(path)


def test_cli_check_rejects_a_bad_workspace(capsys):
    assert main(["check", "--set", "workspace.z_min_m=7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "workspace.z_min_m" in err[0]


# --------------------------------------------------------------------------- verify


def test_margins_are_affine_along_a_segment():
    """Why the samples suffice: the minimum margin along a segment is at one of its ends."""
    rng = np.random.default_rng(0)
    ws = Workspace(x_min=-5, x_max=5, y_min=-3, y_max=8, z_min=0, z_max=4)
    p0, p1 = rng.uniform(-10, 10, (2, 500, 3))
    s = np.linspace(0.0, 1.0, 101)[:, None, None]
    dense = ws.clearance(p0 + s * (p1 - p0)).min(axis=0)
    ends = np.minimum(ws.clearance(p0), ws.clearance(p1))
    np.testing.assert_allclose(dense, ends, atol=1e-12)


def test_unbounded_passes(tmp_path):
    d = flight(tmp_path, "free", z=1.0, lam=-5.0)  # through z = 0: no ground here
    check = verify_result(d).check("workspace")
    assert check.passed and check.summary == "unbounded: nothing to check"
    assert summary_of(d)["workspace_min_margin_m"] is None


def test_dip_below_the_ground_fails(tmp_path):
    d = flight(tmp_path, "dip", z=4.0, lam=-5.0, workspace="\n[workspace]\nz_min_m = 0.0\n")
    # A: z = 4, 1.5, -1 m
    cert = verify_result(d)
    ws = cert.check("workspace")
    assert not ws.passed and not cert.passed
    assert cert.failed == ["workspace"]  # no obstacle, Table 5 and separation are fine
    assert ws.worst == pytest.approx(-1.0)
    assert ws.where == {"t": 1.0, "uav": "A", "bound": "z_min_m", "states": "recorded"}
    assert ws.detail["samples_outside"] == 1
    assert ws.detail["zone_intrusions"] == 2  # z = 1.5 and z = -1
    assert "to the ground (workspace.z_min_m = 0 m)" in ws.summary
    s = summary_of(d)
    assert s["workspace_violations"] == 1 and s["workspace_zone_intrusions"] == 2
    assert s["workspace_min_margin_m"] == pytest.approx(-1.0)
    assert s["certificate"]["failed_checks"] == ["workspace"]
    assert cert.check("summary_agreement").passed


def test_within_the_protection_radius_of_the_ground_fails(tmp_path):
    d = flight(tmp_path, "low", z=6.0, lam=-5.0, workspace="\n[workspace]\nz_min_m = 0.0\n")
    # A: z = 6, 3.5, 1 m: never below the ground, but 1 m < R^p = 2 m above it
    ws = verify_result(d).check("workspace")
    assert not ws.passed
    assert ws.detail["samples_outside"] == 0 and ws.detail["zone_intrusions"] == 1
    assert ws.detail["growth_samples_beyond_tolerance"] == 1
    assert ws.worst == pytest.approx(1.0)


def test_a_start_within_the_protection_radius_may_not_grow(tmp_path):
    # A holds z = 1 m over a ground at 0: inside the R^p zone from the start, never deeper
    d = flight(tmp_path, "skim", z=1.0, workspace="\n[workspace]\nz_min_m = 0.0\n")
    ws = verify_result(d).check("workspace")
    assert ws.passed, ws.summary
    assert ws.detail["zone_intrusions"] == 3 and ws.detail["growth_samples_beyond_tolerance"] == 0


def test_horizontal_bound_and_ceiling(tmp_path):
    box = "\n[workspace]\ny_max_m = 12.0\nz_max_m = 30.0\n"
    d = flight(tmp_path, "box", workspace=box)
    ws = verify_result(d).check("workspace")
    assert not ws.passed
    assert ws.where["bound"] == "y_max_m" and ws.worst == pytest.approx(-3.0)  # A at y = 15
    assert ws.detail["by_bound_m"] == {"y_max_m": pytest.approx(-3.0), "z_max_m": 20.0}
    ok = flight(tmp_path, "roomy", workspace=box.replace("12.0", "40.0"))
    ws = verify_result(ok).check("workspace")
    assert ws.passed and ws.worst == pytest.approx(20.0)  # the ceiling, 20 m above both


# --------------------------------------------------------------------------- figures


def test_figures_draw_the_bounds(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.patches import Rectangle

    from swarmpc.framework.analysis.figures import (
        draw_figures,
        load_result,
        plot_section_view,
        plot_top_view,
        plot_view_3d,
    )

    box = (
        "\n[workspace]\nx_min_m = -20.0\nx_max_m = 50.0\ny_min_m = -5.0\ny_max_m = 40.0\n"
        "z_min_m = 0.0\nz_max_m = 30.0\n"
    )
    d = flight(tmp_path, "drawn", workspace=box)
    result = load_result(d)
    assert result.scenario.workspace == (-20.0, 50.0, -5.0, 40.0, 0.0, 30.0)
    top = plot_top_view(result)
    rects = [p for p in top.axes[0].patches if isinstance(p, Rectangle)]
    assert [(r.get_x(), r.get_y(), r.get_width(), r.get_height()) for r in rects] == [
        (-20.0, -5.0, 70.0, 45.0)
    ]
    section = plot_section_view(result)
    ax = section.axes[0]
    labels = {ln.get_label(): ln.get_ydata()[0] for ln in ax.get_lines()}
    assert labels["ground (workspace.z_min_m)"] == 0.0
    assert labels["ceiling (workspace.z_max_m)"] == 30.0
    lo, hi = ax.get_ylim()
    assert lo <= -5.0 and hi >= 35.0
    view = plot_view_3d(result)
    assert view.axes[0].get_zlim()[0] <= -5.0
    assert len(draw_figures(d)) == 8
    unbounded = load_result(flight(tmp_path, "plain"))
    assert all(math.isinf(v) for v in unbounded.scenario.workspace)
    top = plot_top_view(unbounded)
    assert not [p for p in top.axes[0].patches if isinstance(p, Rectangle)]


def test_a_climb_target_under_a_ceiling_stays_in_the_altitude_band():
    """The z term of a dome below a ceiling pulls to the band the workspace rows allow
    (z_max - R^p), not through the ceiling (eq. 18's target clamped)."""
    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import scenario_from_table

    def table(z_max):
        seg = {"t_start_s": 0.0, "t_end_s": 1.0, "v_mps": 8.0, "yaw_rate_degps": 0.0,
               "climb_rate_mps": 0.0}  # fmt: skip
        start = {"x_m": 0.0, "y_m": 0.0, "z_m": 30.8, "v_mps": 8.0, "psi_deg": 0.0}
        return {
            "scenario": {"name": "dome", "duration_s": 1.0, "dt_s": 0.5, "seed": 1},
            "leader": {**start, "lambda_mps": 0.0, "segments": [seg]},
            "uavs": [{"name": "UAV1", **start}],
            "formation": [
                {"t_start_s": 0.0, "t_end_s": 1.0, "shape": "one", "offsets_m": [[0.0, 0.0, 0.0]]}
            ],  # fmt: skip
            "obstacles": [
                {
                    "kind": "hemisphere",
                    "name": "dome",
                    "x_m": 0.0,
                    "y_m": 60.0,
                    "z_m": 0.0,
                    "radius_m": 40.0,
                }
            ],  # fmt: skip
            "workspace": {"z_min_m": 0.0, "z_max_m": z_max},
        }

    def targets(z_max):
        seen = []
        simulate(
            scenario_from_table(table(z_max)),
            problem_hook=lambda p, meta: seen.append(p.oz[:, 1]),  # (on, target, w, drift)
        )
        return np.concatenate(seen)

    rp = 2.0
    assert np.all(targets(33.0) <= 33.0 - rp + 1e-12)
    free = targets(1000.0)  # the same climb without the ceiling asks for more
    assert free.max() > 33.0 - rp

"""Tests of the course families (swarmpc.framework.io.courses, ``scenario generate --family``).

The passability rules are re-checked here with geometry written in this file: the leader's
straight path, closed-form distances to trees and moving obstacles over time, the column
lanes against each wall's openings, the yawed footprints of the buildings against the main
street. Loading a course needs its obstacle kinds in the registry; those tests skip when a
kind is not registered.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from swarmpc.cli import main
from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.courses import (
    FAMILIES,
    course_table,
    family_parameters,
    generate_course,
    generate_course_text,
)
from swarmpc.framework.io.scenario import parse_scenario, scenario_from_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

R_P = 2.0  # protection radius of the default MPC settings
CLR = R_P + 3.0  # R^p + default clearance_margin_m: distance kept to a passage's edge
SPACING = 8.0  # default slot_spacing_m
CASES = [(6, 0), (6, 3), (1, 1), (40, 2)]


def needs_kinds(table: dict) -> None:
    """Skip unless every obstacle kind of ``table`` is registered."""
    known = set(registry.obstacles.names())
    missing = sorted({o["kind"] for o in table["obstacles"]} - known)
    if missing:
        pytest.skip(f"obstacle kind(s) {', '.join(missing)} not registered yet")


@pytest.fixture(scope="module", params=FAMILIES)
def family(request):
    return request.param


@pytest.fixture(scope="module", params=CASES, ids=lambda c: "N{}-s{}".format(*c))
def course(request, family):
    n, seed = request.param
    return family, n, seed, course_table(family, n, seed)


# --------------------------------------------------------------------------- independent code


def leader_at(table: dict, t: np.ndarray) -> np.ndarray:
    """Leader positions (m) at times t (s), shape (T, 3): straight along +X."""
    ld = table["leader"]
    assert ld["psi_deg"] == 90.0 and len(ld["segments"]) == 1
    seg = ld["segments"][0]
    assert seg["yaw_rate_degps"] == 0.0 and seg["climb_rate_mps"] == 0.0
    t = np.asarray(t, dtype=float)
    return np.stack([ld["v_mps"] * t, np.zeros_like(t), np.full_like(t, ld["z_m"])], axis=-1)


def phase_at(table: dict, t: float) -> dict:
    for ph in table["formation"]:
        if ph["t_start_s"] - 1e-9 <= t < ph["t_end_s"] - 1e-9:
            return ph
    return table["formation"][-1]


def slot_world(table: dict, t: float, offsets: np.ndarray) -> np.ndarray:
    """Eq. 6 for the leader along +X: right = -Y, ahead = +X; (n, 3)."""
    p = leader_at(table, np.array([t]))[0]
    off = np.asarray(offsets, dtype=float)
    return np.column_stack([p[0] + off[:, 1], p[1] - off[:, 0], p[2] + off[:, 2]])


def cylinder_distance(ob: dict, p: np.ndarray) -> np.ndarray:
    """Signed distance (m) from points (P, 3) to a vertical cylinder on z = 0 (outside)."""
    rho = np.hypot(p[:, 0] - ob["x_m"], p[:, 1] - ob["y_m"]) - ob["radius_m"]
    if math.isinf(ob["height_m"]):
        return rho
    dz = np.maximum(p[:, 2] - ob["height_m"], 0.0)
    return np.where(rho > 0, np.hypot(np.maximum(rho, 0.0), dz), np.maximum(rho, -dz))


def footprint_corners(box: dict) -> np.ndarray:
    """Corners (4, 2) of a yawed box footprint, yaw measured like psi (from +Y to +X)."""
    yaw = math.radians(box["yaw_deg"])
    ax = np.array([math.cos(yaw), -math.sin(yaw)])
    ay = np.array([math.sin(yaw), math.cos(yaw)])
    a, b = box["half_width_x_m"], box["half_width_y_m"]
    c = np.array([box["x_m"], box["y_m"]])
    return np.array([c + sa * a * ax + sb * b * ay for sa in (-1, 1) for sb in (-1, 1)])


# --------------------------------------------------------------------------- every family


def test_common_layout(course):
    family, n, seed, table = course
    assert table["workspace"]["z_min_m"] == 0.0
    assert 10.0 <= table["leader"]["z_m"] <= 20.0
    assert table["scenario"]["seed"] == seed
    uavs = np.array([[u["x_m"], u["y_m"], u["z_m"]] for u in table["uavs"]])
    assert uavs.shape == (n, 3)
    assert np.all(uavs[:, 2] - R_P > 0.0)  # above the ground
    if n > 1:
        assert pdist(uavs).min() >= 2 * R_P + 1.0
    dt, duration = table["scenario"]["dt_s"], table["scenario"]["duration_s"]
    phases = table["formation"]
    assert phases[0]["t_start_s"] == 0.0 and phases[-1]["t_end_s"] == duration
    for a, b in itertools.pairwise(phases):
        assert a["t_end_s"] == b["t_start_s"]
    for ph in phases:
        assert ph["t_end_s"] > ph["t_start_s"]
        assert abs(ph["t_start_s"] / dt - round(ph["t_start_s"] / dt)) < 1e-9
        off = np.array(ph["offsets_m"])
        assert off.shape == (n, 3) and np.all(off[:, 2] == 0.0)
        if n > 1:
            assert pdist(off).min() >= SPACING - 1e-5
    names = [o["name"] for o in table["obstacles"]]
    assert len(set(names)) == len(names)


def test_the_course_loads(course):
    family, n, seed, table = course
    needs_kinds(table)
    sc = scenario_from_dict(table)
    assert sc.n_uav == n and len(sc.obstacles) == len(table["obstacles"])
    assert sc.workspace.z_min == 0.0
    text = generate_course_text(family, n, seed)
    assert text.startswith(f"# Generated by `swarmpc scenario generate --family {family}")
    assert parse_scenario(text) == sc
    assert scenario_from_dict(generate_course(family, n, seed)) == sc


def test_same_seed_same_course_other_seed_other_course(family):
    a = course_table(family, 6, 5)
    assert course_table(family, 6, 5) == a
    b = course_table(family, 6, 6)
    assert [u["x_m"] for u in a["uavs"]] != [u["x_m"] for u in b["uavs"]]
    if family != "urban":  # the city's block count does not depend on the seed
        assert a["obstacles"] != b["obstacles"]


def test_shorter_duration_flies_the_same_course(family):
    full = course_table(family, 6, 1)
    short = course_table(family, 6, 1, duration_s=3.0)
    assert short["scenario"]["duration_s"] == 3.0
    assert short["obstacles"] == full["obstacles"] and short["uavs"] == full["uavs"]


@pytest.mark.parametrize("n", [1, 2, 7, 200])
def test_swarm_sizes(family, n):
    table = course_table(family, n, 0)
    assert len(table["uavs"]) == n
    for ph in table["formation"]:
        off = np.array(ph["offsets_m"])
        if n > 1:
            assert pdist(off).min() >= SPACING - 1e-5


# --------------------------------------------------------------------------- forest


@pytest.mark.parametrize(("n", "seed"), CASES)
def test_forest_rules(n, seed):
    table = course_table("forest", n, seed)
    trees = table["obstacles"]
    assert len(trees) == 45
    for tree in trees:
        assert tree["kind"] == "cylinder"
        assert 1.5 <= tree["radius_m"] <= 10.0
        assert 20.0 <= tree["height_m"] <= 40.0
    for a, b in itertools.combinations(trees, 2):  # gap rule
        gap = math.hypot(a["x_m"] - b["x_m"], a["y_m"] - b["y_m"]) - a["radius_m"] - b["radius_m"]
        assert gap >= 6.0 - 1e-9
    t = np.arange(0.0, table["scenario"]["duration_s"] + 1e-9, 0.01)
    path = leader_at(table, t)
    uavs = np.array([[u["x_m"], u["y_m"], u["z_m"]] for u in table["uavs"]])
    for tree in trees:
        assert cylinder_distance(tree, path).min() >= 5.0 - 1e-6  # corridor rule
        assert cylinder_distance(tree, uavs).min() >= 5.0  # start rule


def test_forest_parameters():
    table = course_table("forest", 6, 0, n_trees=10, infinite_trees=True, tree_gap_m=8.0)
    assert len(table["obstacles"]) == 10
    assert all(math.isinf(o["height_m"]) for o in table["obstacles"])


# --------------------------------------------------------------------------- walls


@pytest.mark.parametrize(("n", "seed"), [*CASES, (200, 4)])
def test_walls_let_the_column_through(n, seed):
    table = course_table("walls", n, seed)
    walls = table["obstacles"]
    assert 1 <= len(walls) <= 3
    alt, v = table["leader"]["z_m"], table["leader"]["v_mps"]
    for w in walls:
        assert w["kind"] == "wall" and w["z_min_m"] == 0.0 and w["thickness_m"] == 1.0
        assert w["x0_m"] == w["x1_m"] and w["y0_m"] < 0.0 < w["y1_m"]  # across the path
        assert len(w["openings"]) <= 4
        for a, b in itertools.pairwise(w["openings"]):
            assert b["start_m"] >= a["end_m"] + 2.0
        for o in w["openings"]:
            assert o["z_max_m"] <= w["z_max_m"] - 2.0 and o["z_min_m"] >= 0.0
        half = 0.5 * w["thickness_m"] + CLR
        # every slot of the phase flown while the slot is within R^p + margin of the wall
        for ph in table["formation"]:
            off = np.array(ph["offsets_m"])
            t_pass = (w["x0_m"] - off[:, 1]) / v  # slot i's x reaches the wall
            for i in range(len(off)):
                for t in np.linspace(t_pass[i] - half / v, t_pass[i] + half / v, 5):
                    if not ph["t_start_s"] <= t < ph["t_end_s"]:
                        continue
                    y = -off[i, 0]  # the slot's world y (right = -Y)
                    a = y - w["y0_m"]  # along the wall from (x0, y0)
                    assert any(
                        o["start_m"] + CLR <= a <= o["end_m"] - CLR
                        and o["z_min_m"] + CLR <= alt <= o["z_max_m"] - CLR
                        for o in w["openings"]
                    ), (ph["shape"], i, t, a)


def test_walls_schedule_switches_to_a_column_and_back():
    table = course_table("walls", 6, 0)
    shapes = [ph["shape"] for ph in table["formation"]]
    assert shapes == ["ring", "column", "ring"]
    column = np.array(table["formation"][1]["offsets_m"])
    assert np.ptp(column[:, 0]) == pytest.approx(SPACING)  # 2 abreast
    # the column is ordered before the first slot reaches the first wall
    x_first = min(w["x0_m"] for w in table["obstacles"])
    ring = np.array(table["formation"][0]["offsets_m"])
    reach = (x_first - 0.5 - ring[:, 1].max()) / table["leader"]["v_mps"]
    assert table["formation"][1]["t_start_s"] < reach


def test_walls_with_the_loaded_geometry():
    table = course_table("walls", 6, 2)
    needs_kinds(table)
    sc = scenario_from_dict(table)
    alt = table["leader"]["z_m"]
    column = np.array(table["formation"][1]["offsets_m"])
    for ob, w in zip(sc.obstacles, table["obstacles"], strict=True):
        for lane in np.unique(-column[:, 0]):
            x = np.linspace(w["x0_m"] - 10.0, w["x0_m"] + 10.0, 201)
            pts = np.column_stack([x, np.full_like(x, lane), np.full_like(x, alt)])
            assert ob.signed_distance(pts).min() >= CLR - 1e-6


# --------------------------------------------------------------------------- urban


@pytest.mark.parametrize(("n", "seed"), [*CASES, (200, 4)])
def test_urban_streets_stay_clear(n, seed):
    table = course_table("urban", n, seed)
    boxes = table["obstacles"]
    assert len(boxes) >= 4
    abreast = min(n, max(2, math.ceil(math.sqrt(n) / 2)))
    street = (abreast - 1) * SPACING + 2 * CLR + 4.0  # the default main street
    corners = []
    for b in boxes:
        assert b["kind"] == "box" and b["z_min_m"] == 0.0 and 20.0 <= b["z_max_m"] <= 60.0
        assert abs(b["yaw_deg"]) <= 30.0
        c = footprint_corners(b)
        assert np.abs(c[:, 1]).min() >= street / 2 + 2.0 - 1e-9  # the main street + setback
        corners.append(c)
    lo = np.array([c.min(axis=0) for c in corners])
    hi = np.array([c.max(axis=0) for c in corners])
    for i, j in itertools.combinations(range(len(boxes)), 2):  # streets between the blocks
        gap = np.max(np.maximum(lo[j] - hi[i], lo[i] - hi[j]))
        assert gap >= 12.0 + 4.0 - 1e-9
    # over the city every slot of the formation keeps R^p + margin from the street's edges
    x0, x1 = lo[:, 0].min(), hi[:, 0].max()
    v = table["leader"]["v_mps"]
    for t in np.arange(0.0, table["scenario"]["duration_s"], 0.25):
        pos = slot_world(table, t, phase_at(table, t)["offsets_m"])
        inside = (pos[:, 0] >= x0) & (pos[:, 0] <= x1)
        assert np.all(np.abs(pos[inside, 1]) <= street / 2 - CLR + 1e-9), t
    assert v == 8.0


def test_urban_narrows_only_when_the_street_is_too_narrow():
    wide = course_table("urban", 6, 0, street_width_m=40.0)
    assert [ph["shape"] for ph in wide["formation"]] == ["ring"]
    narrow = course_table("urban", 6, 0, street_width_m=10.0)
    (single,) = [ph for ph in narrow["formation"] if ph["shape"] == "column"]
    assert np.ptp(np.array(single["offsets_m"])[:, 0]) == 0.0  # one abreast: single file


# --------------------------------------------------------------------------- movers


@pytest.mark.parametrize(("n", "seed"), CASES)
def test_movers_encounters_keep_the_leader_clear(n, seed):
    table = course_table("movers", n, seed)
    movers = table["obstacles"]
    assert table["mpc"] == {"horizon_short": 6}
    kinds = []
    t = np.arange(0.0, table["scenario"]["duration_s"] + 1e-9, 0.01)
    path = leader_at(table, t)
    uavs = np.array([[u["x_m"], u["y_m"], u["z_m"]] for u in table["uavs"]])
    for m in movers:
        u = np.array(m["velocity_mps"])
        centre = np.array([m["x_m"], m["y_m"], m.get("z_m", 0.0)]) + t[:, None] * u
        if m["kind"] == "sphere":
            d = np.linalg.norm(path - centre, axis=1) - m["radius_m"]
            d0 = np.linalg.norm(uavs - centre[0], axis=1) - m["radius_m"]
            kinds.append("head_on" if u[0] < 0 else "overtaking")
        else:
            assert math.isinf(m["height_m"]) and u[0] == 0.0 and u[1] != 0.0
            d = np.hypot(*(path[:, :2] - centre[:, :2]).T) - m["radius_m"]
            d0 = np.hypot(*(uavs[:, :2] - centre[0, :2]).T) - m["radius_m"]
            kinds.append("crossing")
        assert d.min() >= 5.0 - 1e-6  # corridor rule in the obstacle's frame
        assert d.min() <= 5.5 + max(
            1.0, np.abs(np.array(table["formation"][0]["offsets_m"])[:, 0]).max()
        )
        assert d0.min() >= 5.0  # start rule
    assert sorted(kinds) == ["crossing", "head_on", "overtaking"]


def test_head_on_sphere_threatens_the_formation():
    table = course_table("movers", 6, 0, crossing=0, overtaking=0)
    (m,) = table["obstacles"]
    assert m["velocity_mps"][0] < 0 and 12.0 <= m["radius_m"] <= 18.0
    slots = np.array(table["formation"][0]["offsets_m"])
    closest = min(
        float(np.min(np.linalg.norm(
            slot_world(table, t, slots) - (np.array([m["x_m"], m["y_m"], m["z_m"]])
                                           + t * np.array(m["velocity_mps"])), axis=1)))
        for t in np.arange(0.0, table["scenario"]["duration_s"], 0.1)
    )  # fmt: skip
    assert closest < m["radius_m"] + R_P  # some slot runs into it: the UAVs must avoid it


# --------------------------------------------------------------------------- mixed


def test_mixed_has_every_section():
    table = course_table("mixed", 6, 1)
    kinds = {o["kind"] for o in table["obstacles"]}
    assert {"cylinder", "wall", "box"} <= kinds
    assert sum(1 for o in table["obstacles"] if "velocity_mps" in o) == 1
    assert table["mpc"] == {"horizon_short": 6}


def test_mixed_repeated_sections_have_unique_names():
    table = course_table("mixed", 6, 0, sections=("forest", "walls", "forest", "walls"),
                         course_length_m=300.0, movers=0)  # fmt: skip
    names = [o["name"] for o in table["obstacles"]]
    assert len(set(names)) == len(names) and "mpc" not in table
    assert sum(1 for o in table["obstacles"] if o["kind"] == "wall") >= 2


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("family", "n", "kwargs", "path", "text"),
    [
        ("forst", 6, {}, "family", "did you mean 'forest'"),
        ("forest", 0, {}, "n_uav", "[1, 200]"),
        ("forest", 201, {}, "n_uav", "[1, 200]"),
        ("forest", 6, {"tree_gap": 8.0}, "tree_gap", "did you mean 'tree_gap_m'"),
        ("walls", 6, {"n_trees": 3}, "n_trees", "unknown parameter of the walls family"),
        ("forest", 6, {"tree_gap_m": 4.0}, "tree_gap_m", "2 R^p = 4"),
        ("forest", 6, {"tree_radius_m": (3.0, 1.0)}, "tree_radius_m", "low <= high"),
        ("walls", 6, {"wall_height_m": 20.0}, "wall_height_m", "must be >= 24"),
        ("walls", 6, {"extra_openings": (0, 5)}, "extra_openings", "high <= 3"),
        ("urban", 6, {"street_width_m": 8.0}, "street_width_m", ">= 2 (R^p"),
        ("urban", 6, {"building_yaw_deg": 100.0}, "building_yaw_deg", "[0, 90]"),
        ("movers", 6, {"head_on": -1}, "head_on", "[0, 20]"),
        ("mixed", 6, {"head_on": 1}, "head_on", "unknown parameter of the mixed family"),
        ("mixed", 6, {"sections": ("forest", "lake")}, "sections", "allowed: forest"),
        ("forest", 6, {"duration_s": 3.2}, "duration_s", "multiple of dt_s"),
        ("forest", 6, {"shape": "star"}, "shape", "allowed: wedge, grid, ring"),
        ("forest", 6, {"approach_m": 2.0}, "approach_m", "start_clearance_m"),
        ("forest", 6, {"slot_spacing_m": 5.0}, "slot_spacing_m", "2 R^p + separation_margin_m"),
        ("forest", 6, {"ceiling_m": 16.0}, "ceiling_m", "altitude + jitter + R^p"),
        ("forest", 6, {"n_trees": 400}, "n_trees", "too dense"),
    ],
)
def test_bad_arguments_name_the_parameter(family, n, kwargs, path, text):
    with pytest.raises(ConfigurationError) as info:
        course_table(family, n, 0, **kwargs)
    assert info.value.path == path
    assert text in str(info.value) and "\n" not in str(info.value)


def test_parameters_of_each_family():
    assert "tree_gap_m" in family_parameters("forest")
    assert "tree_gap_m" not in family_parameters("walls")
    assert "head_on" in family_parameters("movers") and "head_on" not in family_parameters("mixed")


def test_protection_radius_is_the_mpc_default():
    assert MPCSettings().protection_radius == R_P
    table = course_table("forest", 6, 0, protection_radius_m=2.5, slot_spacing_m=9.0)
    assert table["mpc"] == {"protection_radius": 2.5}
    assert "mpc" not in course_table("forest", 6, 0)


# --------------------------------------------------------------------------- CLI


def test_cli_writes_the_course(tmp_path, capsys):
    table = course_table("movers", 4, 2)
    needs_kinds(table)
    out = tmp_path / "movers.toml"
    assert main(["scenario", "generate", "--family", "movers", "--uavs", "4", "--seed", "2",
                 "--out", str(out)]) == 0  # fmt: skip
    assert out.read_text(encoding="utf-8") == generate_course_text("movers", 4, 2)
    assert "wrote" in capsys.readouterr().out
    assert tomllib.loads(out.read_text(encoding="utf-8"))["workspace"] == {"z_min_m": 0.0}
    assert main(["check", str(out)]) == 0


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--family", "lake", "--uavs", "4"], "--family: unknown course family 'lake' (allowed:"),
        (["--family", "forest", "--uavs", "0"], "--uavs: must be an integer in [1, 200]"),
        (["--family", "forest", "--uavs", "4", "--obstacles", "3"], "--obstacles: applies to"),
        (["--family", "forest", "--uavs", "4", "--seed", "-1"], "--seed: must be an integer"),
    ],
)
def test_cli_bad_arguments_exit_2_with_one_line(argv, expected, capsys):
    assert main(["scenario", "generate", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"swarmpc: error: {expected}")
    assert captured.err.count("\n") == 1


COURSE_DIR = Path(__file__).resolve().parent.parent / "validation" / "courses"


@pytest.mark.parametrize("path", sorted(COURSE_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_hand_written_courses_load(path):
    """Every hand-written course of validation/courses loads (``swarmpc check``)."""
    from swarmpc.framework.io.scenario import load_scenario

    sc = load_scenario(str(path))
    assert sc.duration > 0 and len(sc.uav_names) >= 1


def test_there_are_hand_written_courses():
    assert len(list(COURSE_DIR.glob("*.toml"))) >= 10


STRESS_DIR = COURSE_DIR.parent / "stress"


def _written_by_script(directory, out):
    """The files that ``directory/make_courses.py``'s ``main(out)`` writes."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        f"make_courses_{directory.name}", directory / "make_courses.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main(out)


def test_stress_courses_load_and_are_what_their_script_writes(tmp_path):
    """validation/stress holds what validation/stress/make_courses.py generates (the same
    UAVs, obstacles and schedule), and every file loads."""
    from swarmpc.framework.io.scenario import load_scenario

    written = _written_by_script(STRESS_DIR, tmp_path)
    assert len(written) == len(list(STRESS_DIR.glob("*.toml"))) >= 20
    for fresh in written:
        shipped = STRESS_DIR / fresh.name
        new, old = (tomllib.loads(p.read_text()) for p in (fresh, shipped))
        for section in ("uavs", "obstacles", "formation", "leader", "workspace"):
            assert old.get(section) is not None, (fresh.name, section)
            assert new[section] == old[section], (fresh.name, section)
        assert new.get("mpc", {}).get("horizon_short") == old.get("mpc", {}).get("horizon_short")
        sc = load_scenario(str(shipped))
        assert sc.duration > 0


ADVERSARIAL_DIR = COURSE_DIR.parent / "adversarial"


def test_adversarial_courses_are_what_their_script_writes_and_start_clear(tmp_path):
    """validation/adversarial holds what its make_courses.py writes, every file loads, and no
    UAV starts inside an obstacle's protection zone or within 2 R^p of another UAV."""
    from swarmpc.framework.io.scenario import load_scenario

    written = _written_by_script(ADVERSARIAL_DIR, tmp_path)
    assert len(written) == len(list(ADVERSARIAL_DIR.glob("*.toml"))) >= 50
    for fresh in written:
        shipped = ADVERSARIAL_DIR / fresh.name
        assert fresh.read_text() == shipped.read_text(), fresh.name
        sc = load_scenario(str(shipped))
        rp = sc.mpc.protection_radius
        pos, _ = sc.model.kinematics(sc.initial_states)
        for o in sc.obstacles:
            assert np.all(o.signed_distance(pos) > rp), (fresh.name, o.name)
        gaps = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(len(pos)) * 1e9
        assert gaps.min() >= 2 * rp, fresh.name

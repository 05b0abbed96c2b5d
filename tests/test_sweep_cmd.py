"""Tests of ``swarmpc sweep safety`` (swarmpc.commands.sweep_cmd, swarmpc.validation.sweeps).

One tiny sweep is flown through the CLI (one family, one seed, one solver, 3 s, 2 UAVs) and
its three report files are checked against each other and against the run's certificate;
one tiny course file is flown the same way with ``--courses`` (1 s); the summary and the
table are checked on hand-made rows; bad options (and course files that are missing or do
not load) exit with code 2 and one line before anything is flown.
"""

from __future__ import annotations

import csv
import json
import math

import pytest

from swarmpc.cli import main
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.validation import safety_flights, sweeps
from swarmpc.validation.sweeps import (
    SAFETY_COLUMNS,
    CourseFile,
    SafetyCase,
    accepted_seeds,
    course_files,
    safety_table,
    summarise_safety,
)

#: a hand-written course: 2 UAVs in a line abreast, one tree ahead, 20 s (flown for 1 s)
TINY_COURSE = """
# two UAVs and one tree
[scenario]
name = "tiny"
duration_s = 20.0
dt_s = 0.5
seed = 7

[leader]
x_m = 0.0
y_m = 0.0
z_m = 10.0
v_mps = 8.0
psi_deg = 90.0

[[leader.segments]]
t_start_s = 0.0
t_end_s = 20.0
v_mps = 8.0
yaw_rate_degps = 0.0
climb_rate_mps = 0.0

[[uavs]]
x_m = 0.0
y_m = 5.0
z_m = 10.0
v_mps = 8.0
psi_deg = 90.0

[[uavs]]
x_m = 0.0
y_m = -5.0
z_m = 10.0
v_mps = 8.0
psi_deg = 90.0

[[formation]]
t_start_s = 0.0
t_end_s = 20.0
shape = "line"
offsets_m = [[-5.0, 0.0, 0.0], [5.0, 0.0, 0.0]]

[[obstacles]]
kind = "cylinder"
name = "tree"
x_m = 80.0
y_m = 0.0
radius_m = 3.0
height_m = 30.0

[workspace]
z_min_m = 0.0
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    argv = ["sweep", "safety", "--families", "forest", "--seeds", "1", "--solvers", "apcmpio",
            "--uavs", "2", "--duration", "3", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    return out


def test_tiny_sweep_writes_three_consistent_files(tiny, capsys):
    doc = json.loads((tiny / "safety.json").read_text(encoding="utf-8"))
    with (tiny / "safety.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    md = (tiny / "safety.md").read_text(encoding="utf-8")
    assert tuple(rows[0]) == SAFETY_COLUMNS
    assert len(rows) == 1
    row = rows[0]
    assert (row["family"], row["seed"], row["solver"]) == ("forest", "0", "apcmpio")
    assert row["steps"] == "6" and row["error"] == ""
    certified = row["certified"] == "True"
    entry = doc["solvers"]["apcmpio"]
    assert entry["runs"] == 1 and entry["certified"] == int(certified)
    assert doc["families"]["forest"]["solvers"]["apcmpio"]["runs"] == 1
    assert doc["families"]["forest"]["seeds"] == [0]
    for key in (
        "collisions",
        "collisions_along_steps",
        "separation_violations",
        "separation_violations_along_steps",
        "zone_intrusions",
        "table5_violations",
    ):
        assert entry[key] == int(row[key])
        assert doc["families"]["forest"]["solvers"]["apcmpio"][key] == int(row[key])
    assert len(entry["failing_seeds"]) == (0 if certified else 1)
    assert doc["n_uav"] == 2 and doc["duration_s"] == 3.0
    assert doc["command"].startswith("swarmpc sweep safety --families forest --seeds 1")
    # the table in safety.md is the one of the JSON document
    header, lines = safety_table(doc)
    assert "| " + " | ".join(header) + " |" in md
    for line in lines:
        assert "| " + " | ".join(str(c) for c in line) + " |" in md
    # the run directory was written and certified
    run = tiny / "runs" / "forest" / "apcmpio" / "seed-0"
    cert = json.loads((run / "certificate.json").read_text(encoding="utf-8"))
    assert cert["passed"] == certified
    assert (run / "trajectory.csv").is_file() and (run / "summary.json").is_file()


@pytest.fixture(scope="module")
def course_sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("courses")
    (root / "in").mkdir()
    (root / "in" / "tiny.toml").write_text(TINY_COURSE, encoding="utf-8")
    (root / "in" / "README.md").write_text("not a course\n", encoding="utf-8")
    out = root / "out"
    argv = ["sweep", "safety", "--courses", str(root / "in"), "--solvers", "apcmpio",
            "--duration", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    return root, out


def test_course_sweep_reports_each_file_under_its_stem(course_sweep, capsys):
    root, out = course_sweep
    doc = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    with (out / "safety.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    md = (out / "safety.md").read_text(encoding="utf-8")
    assert tuple(rows[0]) == SAFETY_COLUMNS and len(rows) == 1
    row = rows[0]
    # the course's name is its file's stem, its seed the file's [scenario] seed
    assert (row["family"], row["seed"], row["solver"]) == ("tiny", "7", "apcmpio")
    assert row["steps"] == "2" and row["error"] == ""
    certified = row["certified"] == "True"
    assert list(doc["families"]) == ["tiny"]
    assert doc["families"]["tiny"]["seeds"] == [7]
    assert doc["families"]["tiny"]["excluded_seeds"] == []
    entry = doc["families"]["tiny"]["solvers"]["apcmpio"]
    assert entry["runs"] == 1 and entry["certified"] == int(certified)
    assert doc["courses"] == {
        "tiny": {
            "path": str(root / "in" / "tiny.toml"),
            "n_uav": 2,
            "duration_s": 1.0,
            "seed": 7,
        }
    }
    assert doc["duration_s"] == 1.0 and "n_uav" not in doc
    assert doc["command"] == (
        f"swarmpc sweep safety --courses {root / 'in'} --solvers apcmpio --duration 1 --out {out}"
    )
    header, lines = safety_table(doc)
    assert header[0] == "course"
    assert [ln[:4] for ln in lines] == [
        ["tiny", "apcmpio", 1, int(certified)],
        ["all", "apcmpio", 1, int(certified)],
    ]
    assert "| " + " | ".join(header) + " |" in md
    assert "`runs/<course>/<solver>/seed-<seed>`" in md
    assert f"- `tiny`: `{root / 'in' / 'tiny.toml'}` (2 UAVs, 1 s, seed 7)" in md
    assert "refused" not in md
    # the run directory has the layout of the family sweep, certified the same way
    run = out / "runs" / "tiny" / "apcmpio" / "seed-7"
    assert row["directory"] == str(run)
    cert = json.loads((run / "certificate.json").read_text(encoding="utf-8"))
    assert cert["passed"] == certified
    assert (run / "trajectory.csv").is_file() and (run / "summary.json").is_file()


def test_course_files_expand_directories_and_keep_each_file_once(tmp_path):
    (tmp_path / "b.toml").write_text(TINY_COURSE, encoding="utf-8")
    (tmp_path / "a.toml").write_text(TINY_COURSE, encoding="utf-8")
    (tmp_path / "notes.txt").write_text("x", encoding="utf-8")
    other = tmp_path / "more"
    other.mkdir()
    (other / "c.toml").write_text(TINY_COURSE, encoding="utf-8")
    spec = f"{other / 'c.toml'},{tmp_path},{tmp_path / 'a.toml'}"
    courses = course_files(spec, 2.0)
    assert [c.family for c in courses] == ["c", "a", "b"]
    assert courses[1] == CourseFile(str(tmp_path / "a.toml"), 2.0)
    scenario = courses[0].scenario()
    assert (scenario.duration, scenario.seed, scenario.n_uav) == (2.0, 7, 2)
    assert courses[0].scenario(3).seed == 3
    (other / "a.toml").write_text(TINY_COURSE, encoding="utf-8")
    with pytest.raises(ValueError, match="two courses named 'a'"):
        course_files(f"{tmp_path},{other}")


@pytest.mark.parametrize(
    ("files", "argv", "expected"),
    [
        ({}, ["--families", "forest"], "--courses: cannot be combined with --families"),
        ({}, ["--seeds", "2"], "--courses: --seeds does not apply to course files"),
        ({}, ["--uavs", "3"], "--courses: --uavs does not apply to course files"),
        ({}, ["--first-seed", "1"], "--courses: --first-seed does not apply to course files"),
        (
            {},
            ["--duration", "3.2"],
            "--duration: 3.2 s does not fit {dir}/ok.toml: must be a multiple of dt_s=0.5 s",
        ),  # fmt: skip
        (
            {},
            ["--duration", "30"],
            "--duration: 30 s does not fit {dir}/ok.toml: "
            "leader.segments[0].t_end_s: the segments must cover [0, 30] s",
        ),  # fmt: skip
        ({"missing": None}, [], "--courses: {dir}/missing.toml: no such file or directory"),
        (
            {"bad": "[scenario]\nname = 'bad'\n"},
            [],
            "--courses: {dir}/bad.toml: scenario.duration_s: missing required key",
        ),  # fmt: skip
        ({"broken": "[scenario\n"}, [], "--courses: {dir}/broken.toml: "),
        (
            {"bad": TINY_COURSE.replace("radius_m = 3.0", "radius_m = -3.0")},
            [],
            "--courses: {dir}/bad.toml: obstacles[0].radius_m: ",
        ),  # fmt: skip
        ({"empty/": None}, [], "--courses: {dir}/empty: no .toml files in this directory"),
        ({"": None}, [], "--courses: must name at least one TOML file or directory"),
    ],
)
def test_bad_courses_exit_2_with_one_line(files, argv, expected, capsys, tmp_path, monkeypatch):
    import swarmpc.validation.safety_flights as module

    monkeypatch.setattr(module, "safety_task", None)  # nothing may fly
    (tmp_path / "ok.toml").write_text(TINY_COURSE, encoding="utf-8")
    names = [str(tmp_path / "ok.toml")]
    for name, text in files.items():
        if name.endswith("/"):
            (tmp_path / name).mkdir()
            names = [str(tmp_path / name.rstrip("/"))]
        elif name:
            if text is not None:
                (tmp_path / f"{name}.toml").write_text(text, encoding="utf-8")
            names = [str(tmp_path / f"{name}.toml")]
        else:
            names = [","]
    out = tmp_path / "o"
    argv = ["sweep", "safety", "--courses", ",".join(names), "--out", str(out), *argv]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"swarmpc: error: {expected.format(dir=tmp_path)}")
    assert captured.err.count("\n") == 1
    assert not out.exists()


def _row(family, seed, solver, certified=True, check="", **counts):
    row = {c: 0 for c in SAFETY_COLUMNS}
    row.update(family=family, seed=seed, solver=solver, certified=certified, error="")
    row.update(first_failed_check=check, formation_regained=True, regain_times_s=[])
    row.update(min_clearance_m=3.0, min_separation_m=4.5)
    row.update(counts)
    return row


def test_summary_per_family_and_solver():
    rows = [
        _row("forest", 0, "apcmpio"),
        _row("forest", 1, "apcmpio", False, "separation_sampled", separation_violations=3),
        _row("walls", 0, "apcmpio", False, "clearance_sampled", collisions=2, zone_intrusions=5),
        _row("walls", 0, "ipopt", regain_times_s=[2.0, 4.0]),
        _row("walls", 1, "ipopt", formation_regained=False, regain_times_s=[1.0]),
    ]
    doc = summarise_safety(rows, {"forest": [], "walls": [3]}, {"n_uav": 6})
    assert doc["n_uav"] == 6
    a = doc["solvers"]["apcmpio"]
    assert (a["runs"], a["certified"], a["collisions"], a["runs_with_collision"]) == (3, 1, 2, 1)
    assert a["separation_violations"] == 3 and a["zone_intrusions"] == 5
    assert a["failing_seeds"] == [
        {"family": "forest", "seed": 1, "check": "separation_sampled"},
        {"family": "walls", "seed": 0, "check": "clearance_sampled"},
    ]
    i = doc["families"]["walls"]["solvers"]["ipopt"]
    assert (i["runs"], i["certified"], i["formation_regained"]) == (2, 2, 1)
    assert i["regain_time_median_s"] == 2.0
    assert doc["families"]["walls"]["excluded_seeds"] == [3]
    assert doc["families"]["forest"]["solvers"]["apcmpio"]["failing_seeds"] == [
        {"seed": 1, "check": "separation_sampled"}
    ]
    header, lines = safety_table(doc)
    assert [ln[:4] for ln in lines] == [
        ["forest", "apcmpio", 2, 1],
        ["walls", "apcmpio", 1, 0],
        ["walls", "ipopt", 2, 2],
        ["all", "apcmpio", 3, 1],
        ["all", "ipopt", 2, 2],
    ]
    assert lines[1][4] == "1 / 2 / 0" and lines[1][-1] == "0 (clearance_sampled)"
    assert lines[3][-1] == "forest 1 (separation_sampled), walls 0 (clearance_sampled)"


def test_a_pair_too_close_only_between_two_samples_is_counted_in_the_table():
    # every sample keeps 2 R^p, one step does not: the run counts as a separation violation
    # (and a step through an obstacle as a collision), in safety.json and in the table
    rows = [
        _row("forest", 0, "ipopt"),
        _row(
            "forest",
            1,
            "ipopt",
            False,
            "separation_continuous",
            separation_violations_along_steps=1,
            min_separation_continuous_m=3.955,
        ),
        _row("walls", 0, "ipopt", False, "clearance_continuous", collisions_along_steps=2),
    ]
    doc = summarise_safety(rows, {"forest": [], "walls": []})
    a = doc["solvers"]["ipopt"]
    assert (a["runs_with_separation_violation"], a["separation_violations"]) == (1, 0)
    assert a["separation_violations_along_steps"] == 1
    assert a["min_separation_continuous_m"] == 3.955
    assert (a["runs_with_collision"], a["collisions"], a["collisions_along_steps"]) == (1, 0, 2)
    header, lines = safety_table(doc)
    sep = header.index("separation < 2 R^p (runs / samples / steps)")
    col = header.index("collisions (runs / samples / steps)")
    by_family = {(line[0], line[1]): line for line in lines}
    assert by_family["forest", "ipopt"][sep] == "1 / 0 / 1"
    assert by_family["walls", "ipopt"][col] == "1 / 0 / 2"
    assert by_family["all", "ipopt"][sep] == "1 / 0 / 1"


def test_formation_regained_rule():
    formed = [
        {"shape": "ring", "t_start": 0.0, "formed_at": 0.0},
        {"shape": "column", "t_start": 4.0, "formed_at": 6.0},
        {"shape": "ring", "t_start": 20.0, "formed_at": None},
    ]
    gaps = [
        {"lost_at": 3.0, "regained_at": None},  # open at the change to the column, formed
        {"lost_at": 8.0, "regained_at": 11.0},
        {"lost_at": 19.0, "regained_at": None},  # open at the change, the ring never formed
    ]
    row = safety_flights._formation_row({"formed": formed, "formation_gaps": gaps, "steps": 60})
    assert row["formation_losses"] == 3 and not row["formation_regained"]
    assert row["regain_times_s"] == [3.0] and row["regain_time_median_s"] == 3.0
    row = safety_flights._formation_row({"formed": formed[:2], "formation_gaps": gaps[:2]})
    assert row["formation_regained"]
    open_at_end = safety_flights._formation_row({"formed": formed[:1], "formation_gaps": gaps[:1]})
    assert not open_at_end["formation_regained"] and open_at_end["regain_time_median_s"] == ""


def test_accepted_seeds_skip_refused_courses():
    # the generator cannot place the 6 obstacles of seed 14 for 6 UAVs in 30 s
    assert accepted_seeds(SafetyCase("field", 6, 30.0, 6), 15) == ([*range(14), 15], [14])
    assert accepted_seeds(SafetyCase("movers", 6), 3) == ([0, 1, 2], [])


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--families", "forest,lake"], "--families: unknown family 'lake' (allowed: forest, "),
        (["--solvers", "apcmpio,nope"], "--solvers: unknown solver 'nope'; known: apcmpio"),
        (["--seeds", "0"], "--seeds: must be an integer >= 1, got 0"),
        (["--duration", "3.2"], "--duration: must be a multiple of dt_s=0.5 s, got 3.2"),
        (["--uavs", "0"], "--uavs: must be an integer in [1, 200], got 0"),
        (["--uavs", "6,x"], "--uavs: must be a UAV count or a comma-separated list of them"),
        (["--uavs", "6,300"], "--uavs: must be an integer in [1, 200], got 300"),
        (["--obstacles", "3"], "--obstacles: applies to the family 'field' only"),
        (["--workers", "0"], "--workers: must be an integer >= 1, got 0"),
        (
            ["--families", "forest", "--seeds", "1", "--set", "mpc.coordination=parallel"],
            "--set: mpc.coordination: must be one of 'sequential', 'synchronous', got 'parallel'",
        ),
        (["--families", "forest", "--seeds", "1", "--set", "mpc.horizon_shrt=3"], "--set: "),
    ],
)
def test_bad_options_exit_2_with_one_line(argv, expected, capsys, tmp_path):
    assert main(["sweep", "safety", "--out", str(tmp_path / "o"), *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"swarmpc: error: {expected}")
    assert captured.err.count("\n") == 1


def test_unknown_sweep_exits_2(capsys):
    with pytest.raises(SystemExit) as info:
        main(["sweep", "faults"])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'faults'" in err and err.count("\n") == 1


def test_module_entry_is_the_cli_with_the_field_family(monkeypatch):
    seen = []
    monkeypatch.setattr(sweeps, "swarmpc_main", lambda argv: seen.append(argv) or 0)
    assert sweeps.main(["safety", "--seeds", "3", "--obstacles", "4"]) == 0
    assert sweeps.main(["safety", "--families", "forest"]) == 0
    assert sweeps.main(["safety", "--courses=validation/courses"]) == 0
    assert seen == [
        ["sweep", "safety", "--families", "field", "--seeds", "3", "--obstacles", "4"],
        ["sweep", "safety", "--families", "forest"],
        ["sweep", "safety", "--courses=validation/courses"],
    ]
    assert sweeps.main(["faults"]) == 2


def test_a_loss_open_at_an_early_end_is_not_judged():
    formed = [
        {"shape": "column", "t_start": 0.0, "formed_at": 0.0},
        {"shape": "ring", "t_start": 33.0, "formed_at": None},
    ]
    gaps = [{"lost_at": 31.0, "regained_at": None}]  # open at the change to a ring 1.5 s long
    short = {"formed": formed, "formation_gaps": gaps, "end_s": 34.5, "last_detection_s": 20.0}
    row = safety_flights._formation_row(short)
    assert row["formation_verdict"] == "unjudged" and not row["formation_regained"]
    # the same loss with 12 s of flight after the change: judged, and not regained
    long = dict(short, end_s=45.0)
    assert safety_flights._formation_row(long)["formation_verdict"] == "open"
    # a field that lasts to 2 s before the end: not judged, even for a loss from t = 1 s
    forest = [{"shape": "grid", "t_start": 0.0, "formed_at": 0.0}]
    in_field = {
        "formed": forest,
        "formation_gaps": [{"lost_at": 1.0, "regained_at": None}],
        "end_s": 32.0,
        "last_detection_s": 30.0,
    }
    assert safety_flights._formation_row(in_field)["formation_verdict"] == "unjudged"
    assert safety_flights._formation_row(dict(in_field, last_detection_s=12.0))[
        "formation_verdict"
    ] == ("open")
    rows = [
        _row("forest", 0, "apcmpio", formation_regained=False, formation_verdict="unjudged"),
        _row("forest", 1, "apcmpio"),
        _row("forest", 2, "apcmpio", formation_regained=False, formation_verdict="open"),
    ]
    doc = summarise_safety(rows, {"forest": []})
    e = doc["solvers"]["apcmpio"]
    assert (e["formation_regained"], e["formation_unjudged"]) == (1, 1)
    _, lines = safety_table(doc)
    assert lines[-1][8] == "1 / 2 (1 not judged)"


def test_safety_layer_triggers_are_counted_per_flight():
    rows = [
        _row("movers", 0, "apcmpio", manoeuvres=3, uncertified_steps=1),
        _row("movers", 1, "apcmpio"),
    ]
    doc = summarise_safety(rows, {"movers": []})
    e = doc["solvers"]["apcmpio"]
    assert (e["manoeuvres"], e["uncertified_steps"], e["runs_with_safety_layer"]) == (3, 1, 1)
    header, lines = safety_table(doc)
    col = header.index("safety layer per flight (manoeuvres / uncertified steps, mean)")
    assert lines[-1][col] == "1.5 / 0.5"
    row = safety_flights._formation_row({"formed": [], "formation_gaps": []})
    assert row["formation_verdict"] == "regained"


def test_set_changes_every_course_and_is_quoted_in_the_report(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "tiny.toml").write_text(TINY_COURSE, encoding="utf-8")
    out = tmp_path / "out"
    argv = ["sweep", "safety", "--courses", str(tmp_path / "in"), "--solvers", "apcmpio",
            "--set", "mpc.coordination=synchronous", "--set", "mpc.horizon_short=5",
            "--duration", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    assert "--set mpc.coordination=synchronous --set mpc.horizon_short=5" in doc["command"]
    run = out / "runs" / "tiny" / "apcmpio" / "seed-7"
    from swarmpc.framework.io.scenario import load_scenario

    flown = load_scenario(run / "scenario.toml")
    assert flown.mpc.coordination == "synchronous" and flown.mpc.horizon_short == 5
    # the seeded families take the same overrides
    case = SafetyCase("forest", 2, 3.0, overrides=("mpc.coordination=synchronous",))
    assert case.scenario(accepted_seeds(case, 1)[0][0]).mpc.coordination == "synchronous"


def test_resume_flies_only_the_missing_runs_and_reports_the_same(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    base = ["sweep", "safety", "--families", "forest", "--solvers", "apcmpio", "--uavs", "2",
            "--duration", "1", "--out", str(out), "--quiet"]  # fmt: skip
    flown: list[tuple[str, int, str]] = []
    task = safety_flights.safety_task

    def counting(case, seed, solver, where):
        flown.append((case.name, seed, solver))
        return task(case, seed, solver, where)

    monkeypatch.setattr(safety_flights, "safety_task", counting)
    assert main([*base, "--seeds", "1"]) == 0
    assert flown == [("forest", 0, "apcmpio")]
    first = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    # extended to two seeds: only the second is flown, the first is read back
    assert main([*base, "--seeds", "2", "--resume"]) == 0
    assert flown == [("forest", 0, "apcmpio"), ("forest", 1, "apcmpio")]
    doc = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    assert doc["runs_resumed"] == 1 and doc["families"]["forest"]["seeds"] == [0, 1]
    # nothing missing: nothing flown, and the report of the two seeds is the same
    assert main([*base, "--seeds", "2", "--resume"]) == 0
    assert len(flown) == 2
    again = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    assert again["runs_resumed"] == 2
    for key in ("solvers", "families", "command"):
        assert again[key] == doc[key]
    assert first["families"]["forest"]["solvers"]["apcmpio"]["runs"] == 1
    # without --resume the journal starts again: the run is flown anew
    assert main([*base, "--seeds", "1"]) == 0
    assert len(flown) == 3
    lines = (out / "runs.jsonl").read_text(encoding="utf-8").splitlines()
    assert len(lines) == 2 and "journal" in json.loads(lines[0])


def test_a_serial_sweep_journals_each_flight_before_the_next(tmp_path, monkeypatch):
    """--workers 1 flies in this process: a sweep killed after its first flight must have
    that flight in the journal (--resume keeps it), not lose every flight until the end."""
    out = tmp_path / "out"
    argv = ["sweep", "safety", "--families", "forest", "--seeds", "2", "--solvers", "apcmpio",
            "--uavs", "2", "--duration", "1", "--out", str(out), "--quiet"]  # fmt: skip
    task = safety_flights.safety_task
    journalled: list[int] = []

    def watching(case, seed, solver, where):
        lines = (out / "runs.jsonl").read_text(encoding="utf-8").splitlines()
        journalled.append(len(lines) - 1)  # rows before this flight (line 1: the header)
        if seed == 1:
            raise KeyboardInterrupt  # killed during the second flight
        return task(case, seed, solver, where)

    monkeypatch.setattr(safety_flights, "safety_task", watching)
    assert main(argv) == 130  # "swarmpc: interrupted"
    assert journalled == [0, 1]
    monkeypatch.setattr(safety_flights, "safety_task", task)
    assert main([*argv, "--resume"]) == 0
    doc = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    assert doc["runs_resumed"] == 1 and doc["families"]["forest"]["seeds"] == [0, 1]


def test_resume_refuses_a_journal_of_other_options(tmp_path, capsys):
    out = tmp_path / "out"
    base = ["sweep", "safety", "--families", "forest", "--seeds", "1", "--solvers", "apcmpio",
            "--uavs", "2", "--out", str(out), "--quiet"]  # fmt: skip
    assert main([*base, "--duration", "1"]) == 0
    capsys.readouterr()
    assert main([*base, "--duration", "2", "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("swarmpc: error: --resume: ")
    assert "differs in duration_s" in err and err.count("\n") == 1


def test_journal_drops_a_truncated_last_line_and_refuses_damage(tmp_path):
    from swarmpc.validation.journal import Journal

    path = tmp_path / "j.jsonl"
    j = Journal(path, sweeps.journal_key, {"code": "x"}, resume=False)
    stored = j.add({"family": "forest", "seed": 3, "solver": "pio", "min_clearance_m": math.inf})
    assert stored["min_clearance_m"] is None  # as it reads back
    with path.open("a", encoding="utf-8") as fh:
        fh.write('{"family": "forest", "se')  # a campaign killed mid-write
    back = Journal(path, sweeps.journal_key, {"code": "x"})
    assert ("forest", 3, "pio") in back and len(back) == 1
    assert path.read_text(encoding="utf-8").count("\n") == 2  # the torn line is gone
    path.write_text('{"journal": {"code": "x"}}\nnot json\n{}\n', encoding="utf-8")
    with pytest.raises(ConfigurationError, match="line 2 is not JSON"):
        Journal(path, sweeps.journal_key, {"code": "x"})
    Journal(path, sweeps.journal_key, {"code": "x"}, resume=False)
    with pytest.raises(ConfigurationError, match="differs in code"):
        Journal(path, sweeps.journal_key, {"code": "y"}, resume=True)


def test_several_swarm_sizes_label_each_family(tmp_path):
    out = tmp_path / "out"
    argv = ["sweep", "safety", "--families", "forest", "--seeds", "1", "--solvers", "apcmpio",
            "--uavs", "2,3", "--duration", "1", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads((out / "safety.json").read_text(encoding="utf-8"))
    assert list(doc["families"]) == ["forest-2uav", "forest-3uav"] and doc["n_uav"] == [2, 3]
    for n in (2, 3):
        run = out / "runs" / f"forest-{n}uav" / "apcmpio" / "seed-0"
        assert json.loads((run / "summary.json").read_text(encoding="utf-8"))["n_uav"] == n
    assert "--uavs 2,3" in doc["command"]

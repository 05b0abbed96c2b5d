"""``swarmpc validate``: report files, numbers against independent recomputation, executors."""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarmpc.cli import main
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError, PluginError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.validation.closed_loop import TIME_COLUMNS, run_closed_loop
from swarmpc.validation.executors import make_executor
from swarmpc.validation.report import pairwise_wins

pytestmark = pytest.mark.long(seconds=60)

SHORT = "scenario.duration_s=4"  # 8 steps of the paper scenario
# the hard rows on N_p only (the paper's own setting): each multi-start IPOPT reference solve is
# ~3x cheaper than with the 9 s safety horizon; the command's files, figures and numbers do not
# depend on it (the shipped problem is validated in tests/test_validation.py)
ROWS = "mpc.safety_horizon=0"
OVERRIDES = [SHORT, ROWS]
SOLVERS = ("apcmpio", "pso", "ipopt")


def validate_args(every: int) -> list[str]:
    """The command line of the module's validation runs, keeping every ``every``-th step."""
    return [
        "validate",
        "--set",
        SHORT,
        "--set",
        ROWS,
        "--seeds",
        "2",
        "--every",
        str(every),
        "--solvers",
        ",".join(SOLVERS),
        "--quiet",
    ]


ARGS = validate_args(4)
PNGS = (
    "gap_distribution.png",
    "objective_per_step.png",
    "runtime_per_step.png",
    "total_objective.png",
    "solve_time_distribution.png",
)
CSVS = ("instances.csv", "closed_loop.csv", "closed_loop_steps.csv", "summary_by_phase.csv")
TOL = 1e-6  # hard-violation tolerance of the summary


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def time_free(path: Path) -> list[dict[str, str]]:
    """The rows of a CSV without the columns that measure time."""
    drop = set(TIME_COLUMNS) | {"time_ms", "solve_time_ms"}
    return [{k: v for k, v in r.items() if k not in drop} for r in read_csv(path)]


# The equivalence tests (executors, --skip-closed-loop, the library call) compare two runs of
# the same configuration, so they keep only the step k = 0 (12 instances instead of 24).
SMALL_ARGS = validate_args(8)


def run_cli(out: Path, *extra: str) -> int:
    return main([*ARGS, *extra, "--out", str(out)])


def run_small(out: Path, *extra: str) -> int:
    """The CLI on the small configuration."""
    return main([*SMALL_ARGS, *extra, "--out", str(out)])


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("validate") / "serial"
    assert run_cli(out) == 0
    return out


@pytest.fixture(scope="module")
def small_report(tmp_path_factory) -> Path:
    """The small configuration in this process, the reference of the equivalence tests."""
    out = tmp_path_factory.mktemp("validate") / "small"
    assert run_small(out) == 0
    return out


# --- the files ------------------------------------------------------------------------------


def test_report_directory_has_every_file(report, capsys):
    for name in (*CSVS, *PNGS, "report.md", "validation.json"):
        assert (report / name).is_file(), name
    for name in PNGS:
        assert (report / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (report / "report.md").read_text()
    # every embedded figure is a relative link to a file of the directory
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert set(links) == set(PNGS)
    # the command that produced it, and the targets next to the measured values
    assert f"--solvers {','.join(SOLVERS)} --seeds 2 --every 4 --set {SHORT} --set {ROWS}" in text
    assert "apcmpio: median gap <= 0.5 %" in text
    assert "| apcmpio | 24 |" in text  # 2 kept steps x 6 UAVs x (xy, z)


def test_validation_json_equals_a_recomputation_from_instances_csv(report):
    doc = json.loads((report / "validation.json").read_text())
    rows = read_csv(report / "instances.csv")
    assert doc["gap_denominator"] == "free" and doc["feasibility_tolerance"] == TOL
    assert doc["instances"] == len({r["instance"] for r in rows}) == 24
    by_inst: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        by_inst.setdefault(r["instance"], []).append(r)
    feasible_known = {i for i, rs in by_inst.items() if any(o["feasible"] == "True" for o in rs)}
    assert doc["no_feasible_plan"] == doc["instances"] - len(feasible_known)
    for name in SOLVERS:
        mine = [r for r in rows if r["solver"] == name]
        assert len(mine) == doc["instances"]
        # the gaps recomputed from the cost columns: best feasible cost of the instance, and
        # against the part of it the subproblem can change (fixed_cost: the other part of
        # eqs. 21-22, the same for every answer of the instance)
        gaps, totals = [], []
        for r in mine:
            answers = by_inst[r["instance"]]
            fixed = [float(o["fixed_cost"]) for o in answers]
            assert max(fixed) - min(fixed) <= 1e-9 * max(1.0, abs(fixed[0]))
            ok = [o for o in answers if o["feasible"] == "True"]
            if r["feasible"] == "True":
                best = min(ok, key=lambda o: float(o["cost"]))
                j_best, diff = float(best["cost"]), float(r["cost"]) - float(best["cost"])
                free = j_best - float(best["fixed_cost"])
                gaps.append(diff / max(abs(free), 1e-6))
                totals.append(diff / max(abs(j_best), 1e-6))
        gaps, totals = np.array(gaps), np.array(totals)
        entry = doc[name]
        assert entry["n_gaps"] == len(gaps)
        assert entry["gap_median"] == pytest.approx(np.median(gaps), rel=1e-9, abs=1e-15)
        assert entry["gap_p95"] == pytest.approx(np.percentile(gaps, 95), rel=1e-9, abs=1e-15)
        assert entry["gap_max"] == pytest.approx(gaps.max(), rel=1e-9, abs=1e-15)
        assert entry["gap_total_max"] == pytest.approx(totals.max(), rel=1e-9, abs=1e-15)
        # the free part is smaller than the whole cost: its gaps are never the smaller ones
        assert np.all(gaps >= totals - 1e-15)
        assert entry["hard_violations"] == sum(float(r["violation"]) > TOL for r in mine)
        assert entry["infeasible_instances"] == sum(
            r["feasible"] == "False" and r["instance"] in feasible_known for r in mine
        )
        times = [float(r["time_ms"]) for r in mine]
        assert entry["time_median_ms"] == pytest.approx(np.median(times), rel=1e-12)
    # summary_by_phase.csv: the "all" rows carry the same figures
    phase = {(r["solver"], r["phase"]): r for r in read_csv(report / "summary_by_phase.csv")}
    for name in SOLVERS:
        assert float(phase[name, "all"]["gap_median"]) == doc[name]["gap_median"]
        n_by_phase = [int(r["n"]) for (s, p), r in phase.items() if s == name and p != "all"]
        assert sum(n_by_phase) == doc["instances"]


def test_closed_loop_figures_equal_a_separate_simulate(report):
    rows = {(r["solver"], int(r["seed"])): r for r in read_csv(report / "closed_loop.csv")}
    assert set(rows) == {(s, k) for s in SOLVERS for k in (0, 1)}
    steps = read_csv(report / "closed_loop_steps.csv")
    sc = load_scenario(None, OVERRIDES)
    # pso seed 1 ran as a task; apcmpio seed 0 is the recording run, reused
    for solver, seed in (("pso", 1), ("apcmpio", 0)):
        run = simulate(sc, solver_name=solver, seed=seed)
        row = rows[solver, seed]
        assert float(row["total_objective"]) == pytest.approx(run.cost.sum(), rel=1e-12)
        per_step = [
            float(r["objective"]) for r in steps if (r["solver"], r["seed"]) == (solver, str(seed))
        ]
        np.testing.assert_allclose(per_step, run.cost.sum(axis=1), rtol=1e-12)
        # formation error and separation from the states, independently of swarmpc.metrics
        e = np.hypot(*(run.states[..., i] - run.reference[..., j] for i, j in ((0, 0), (1, 1))))
        assert float(row["formation_error_xy_mean_m"]) == pytest.approx(e.mean(), rel=1e-12)
        pos = run.states[..., [0, 1, 4]]
        d = np.linalg.norm(pos[:, :, None] - pos[:, None, :], axis=-1)
        d[:, np.arange(sc.n_uav), np.arange(sc.n_uav)] = np.inf
        assert float(row["min_separation_m"]) == pytest.approx(d.min(), rel=1e-12)
    # validation.json: mean and spread across seeds of the per-seed figures
    closed = json.loads((report / "validation.json").read_text())["closed_loop"]
    assert closed["seeds"] == [0, 1]
    for name in SOLVERS:
        tot = np.array([float(rows[name, k]["total_objective"]) for k in (0, 1)])
        stat = closed["solvers"][name]["total_objective"]
        assert stat["mean"] == pytest.approx(tot.mean(), rel=1e-12)
        assert stat["std"] == pytest.approx(tot.std(ddof=1), rel=1e-9, abs=1e-9)
        curve = np.mean(
            [
                [float(r["objective"]) for r in steps if r["solver"] == name and r["seed"] == s]
                for s in ("0", "1")
            ],
            axis=0,
        )
        np.testing.assert_allclose(closed["solvers"][name]["objective_per_step_mean"], curve)


def test_report_states_the_fig22_ordering_of_the_measured_means(report):
    rows = read_csv(report / "closed_loop.csv")
    means = {
        s: np.mean([float(r["total_objective"]) for r in rows if r["solver"] == s])
        for s in ("apcmpio", "pso")
    }
    text = (report / "report.md").read_text()
    if means["apcmpio"] < means["pso"]:
        assert "ordering of the paper's Fig. 22 holds" in text
    else:
        assert "ordering of the paper's Fig. 22 does **not** hold: pso" in text


def test_skip_closed_loop_writes_the_same_instance_part_only(small_report, tmp_path, capsys):
    assert run_small(tmp_path, "--skip-closed-loop") == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"validation report: {tmp_path / 'report.md'}"
    assert any(line.split()[:1] == ["apcmpio"] for line in out.splitlines())
    assert time_free(tmp_path / "instances.csv") == time_free(small_report / "instances.csv")
    assert not (tmp_path / "closed_loop.csv").exists()
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert doc["closed_loop"]["seeds"] == [] and doc["closed_loop"]["solvers"] == {}
    assert "Skipped (`--skip-closed-loop`)" in (tmp_path / "report.md").read_text()


def test_a_script_calling_the_library_gets_the_cli_report(small_report, tmp_path):
    """``swarmpc.validation.validate`` is what the CLI runs: the same rows for the same
    scenario, solvers and steps (the same-instance part here), and the returned document is
    the file it wrote."""
    from swarmpc.validation import validate

    sc = load_scenario(None, OVERRIDES)
    doc = validate(sc, solvers=SOLVERS, every=8, closed_loop=False, out=tmp_path)
    assert time_free(tmp_path / "instances.csv") == time_free(small_report / "instances.csv")
    assert doc == json.loads((tmp_path / "validation.json").read_text())
    assert doc["closed_loop"]["solvers"] == {}
    with pytest.raises(ConfigurationError, match=r"^seeds: must be an integer >= 1, got 0$"):
        validate(sc, solvers=SOLVERS, seeds=0, out=tmp_path)
    with pytest.raises(PluginError, match=r"^solvers: unknown solver 'apcmpoi'"):
        validate(sc, solvers=["apcmpoi"], out=tmp_path)


# --- executors ------------------------------------------------------------------------------


def test_two_worker_processes_give_the_same_rows(small_report, tmp_path):
    assert run_small(tmp_path, "--workers", "2") == 0
    for name in CSVS[:3]:
        assert time_free(tmp_path / name) == time_free(small_report / name), name


def test_dask_local_cluster_gives_the_same_rows(small_report, tmp_path):
    pytest.importorskip("distributed", reason="Dask (distributed) is not installed")
    assert run_small(tmp_path, "--scheduler", "local") == 0
    for name in CSVS[:3]:
        assert time_free(tmp_path / name) == time_free(small_report / name), name


def test_dask_worker_processes_run_the_same_closed_loops():
    pytest.importorskip("distributed", reason="Dask (distributed) is not installed")
    sc = load_scenario(None, ["scenario.duration_s=1.5"])
    here = run_closed_loop(sc, ["pso"], [0, 1])
    with make_executor(workers=2, scheduler="local") as ex:
        there = run_closed_loop(sc, ["pso"], [0, 1], executor=ex)
    assert [(r.solver, r.seed) for r in there] == [("pso", 0), ("pso", 1)]
    for a, b in zip(here, there, strict=True):
        np.testing.assert_array_equal(a.objective, b.objective)
        assert {k: v for k, v in a.metrics.items() if k not in TIME_COLUMNS} == {
            k: v for k, v in b.metrics.items() if k not in TIME_COLUMNS
        }


# --- user mistakes --------------------------------------------------------------------------


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_unknown_solver_is_one_line_naming_the_known_solvers(tmp_path, capsys):
    code = main(["validate", "--solvers", "apcmpio,psoo", "--out", str(tmp_path)])
    assert code == 2
    err = _one_line_error(capsys)
    assert "--solvers" in err and "'psoo'" in err
    for known in ("apcmpio", "apcmpio+ipopt", "cmpio", "ipopt", "pio", "pso"):
        assert known in err


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--seeds", "0"], "--seeds: must be an integer >= 1, got 0"),
        (["--every", "0"], "--every: must be an integer >= 1, got 0"),
        (["--workers", "0"], "--workers: must be an integer >= 1, got 0"),
        (["--skip-closed-loop", "--skip-instances"], "--skip-instances"),
        (["--faults", "--losses", "0,x"], "--losses: must be comma-separated float values"),
        (["--faults", "--losses", "1.5"], "--losses: must be in [0, 1], got 1.5"),
        (["--set", "scenario.duration_s=-1"], "scenario.duration_s"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(options, named, tmp_path, capsys):
    assert main(["validate", *options, "--out", str(tmp_path)]) == 2
    assert named in _one_line_error(capsys)


def test_missing_dask_is_exit_3_with_the_install_hint(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    code = main([*ARGS, "--scheduler", "local", "--out", str(tmp_path)])
    assert code == 3
    err = _one_line_error(capsys)
    assert "pip install" in err and "dask[distributed]" in err


def test_python_m_swarmpc_validation_help():
    proc = subprocess.run(
        [sys.executable, "-m", "swarmpc.validation", "--help"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: swarmpc validate")
    for option in ("--solvers", "--seeds", "--workers", "--scheduler", "--every"):
        assert option in proc.stdout


# --- the hybrid's count against a single IPOPT ----------------------------------------------


def test_pairwise_wins_counts_lower_costs_beyond_the_margin():
    def row(i, solver, cost, feasible=True):
        return {"instance": i, "solver": solver, "cost": cost, "feasible": feasible}

    rows = [
        row(0, "h", 1.0), row(0, "i", 1.0 + 1e-6),  # lower by 1e-6 relative: a win
        row(1, "h", 1.0), row(1, "i", 1.0 + 1e-10),  # within 1e-9: equal
        row(2, "h", 2.0), row(2, "i", 1.0),  # higher
        row(3, "h", 5.0), row(3, "i", 1.0, feasible=False),  # feasible where i is not
        row(4, "h", 1.0, feasible=False), row(4, "i", 9.0),
    ]  # fmt: skip
    assert pairwise_wins(rows, "h", "i") == {
        "compared": 5,
        "lower_cost": 1,
        "higher_cost": 1,
        "equal": 1,
        "feasible_only_solver": 1,
        "feasible_only_other": 1,
    }
    assert pairwise_wins(rows, "h", "nobody") is None


def test_fault_sweep_writes_a_table_and_a_figure(tmp_path, capsys):
    out = tmp_path / "faults"
    code = main(
        [
            "validate",
            "--faults",
            "--losses",
            "0,1",
            "--delays",
            "0,2",
            "--set",
            "scenario.duration_s=3",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    rows = list(csv.DictReader((out / "faults.csv").open()))
    assert [(r["packet_loss"], r["delay_steps"]) for r in rows] == [
        ("0.0", "0"),
        ("0.0", "2"),
        ("1.0", "0"),
        ("1.0", "2"),
    ]
    assert (out / "faults.png").stat().st_size > 0
    md = (out / "faults.md").read_text()
    assert "Communication-fault sweep" in md and "--faults --losses 0,1 --delays 0,2" in md
    by = {(r["packet_loss"], r["delay_steps"]): r for r in rows}
    # perfect links lose nothing; with loss 1 every plan is lost
    assert by[("0.0", "0")]["plans_lost"] == "0"
    assert by[("1.0", "0")]["plans_lost"] == by[("1.0", "0")]["plans_sent"] != "0"
    # separation along the steps (closed form) is never above the one at the samples
    for r in rows:
        assert float(r["min_separation_along_steps_m"]) <= float(r["min_separation_m"]) + 1e-9
        assert int(r["separation_violations_along_steps"]) >= 0
    assert "min separation at the samples / along steps (m)" in md
    # protection zones counted on the true states (no noise: the start's intrusion holds)
    assert "zone growth (samples)" in md and {r["zone_growth_samples"] for r in rows} == {"0"}


def test_fault_sweep_journals_each_cell_and_resumes_only_the_missing_ones(
    tmp_path, capsys, monkeypatch
):
    import swarmpc.validation.fault_flights as ff

    out = tmp_path / "faults"
    base = ["validate", "--faults", "--delays", "0", "--set", "scenario.duration_s=2"]
    assert main([*base, "--losses", "0,1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    # one progress line per cell as it lands, and one journal line per cell (plus the header)
    assert "1/2 noise 0 loss" in err and "2/2 noise 0 loss" in err
    assert "zone growth 0, Table 5 violations 0" in err
    lines = (out / "faults.jsonl").read_text().splitlines()
    assert len(lines) == 3 and "journal" in json.loads(lines[0])
    first = list(csv.DictReader((out / "faults.csv").open()))

    flown = []
    real = ff.fault_task

    def counting(scenario, loss, delay, noise, seed):
        flown.append((loss, delay, noise))
        return real(scenario, loss, delay, noise, seed)

    monkeypatch.setattr(ff, "fault_task", counting)
    assert main([*base, "--losses", "0,0.5,1", "--resume", "--out", str(out)]) == 0
    assert "2 of 3 cells already in" in capsys.readouterr().err
    assert flown == [(0.5, 0, 0.0)]
    rows = list(csv.DictReader((out / "faults.csv").open()))
    assert [r["packet_loss"] for r in rows] == ["0.0", "0.5", "1.0"]
    assert rows[0] == first[0] and rows[2] == first[1]  # the journalled cells, read back

    # a journal of another campaign (other overrides) is refused, naming the option
    code = main([*base, "--losses", "0", "--set", "mpc.horizon_short=4", "--resume",
                 "--out", str(out)])  # fmt: skip
    assert code == 2
    assert "--resume" in capsys.readouterr().err and flown == [(0.5, 0, 0.0)]


def test_resume_without_faults_is_refused(capsys):
    assert main(["validate", "--resume", "--skip-closed-loop"]) == 2
    assert "--resume: only with --faults" in capsys.readouterr().err

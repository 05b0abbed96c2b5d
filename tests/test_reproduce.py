"""``swarmpc reproduce``: each claim's verdict from its measurement, and the report files."""

from __future__ import annotations

import json

import pytest

from swarmpc.cli import main
from swarmpc.validation.reproduce import PAPER, campaign_claims, flight_claims

pytestmark = pytest.mark.long(seconds=18)


def summary(**over):
    """A flight summary with the fields the claims read (the paper run's figures)."""
    base = {
        "formed": [
            {"shape": "hexagon", "t_start": 0.0, "formed_at": 9.0},
            {"shape": "triangle", "t_start": 15.0, "formed_at": 20.5},
        ],
        "formation_gaps": [
            {
                "shape": "triangle",
                "lost_at": 32.0,
                "regained_at": 40.0,
                "obstacles": ["thunderstorm area 2"],
            }
        ],
        "end_s": 100.0,
        "table5_violations": {"total": 0},
        "certificate": {"certified": True},
        "collisions": 0,
        "min_separation_along_steps_m": 4.008,
        "horizon_values": [4, 6],
        "horizon_switches": 36,
        "formation_error_xy_final_m": 0.08,
        "solve_time_median_s": 0.011,
    }
    return {**base, **over}


def by_id(claims):
    return {c["id"]: c for c in claims}


def test_the_paper_runs_claims_are_judged_against_the_papers_numbers():
    c = by_id(flight_claims(summary(), "runs/paper"))
    assert (c["hexagon_formed"]["holds"], c["hexagon_formed"]["measured"]) == (False, "9 s")
    assert c["hexagon_formed"]["paper"] == f"{PAPER['hexagon_formed_s']:g} s"
    assert c["triangle_formed"]["holds"] is False
    assert c["regained_after_thunderstorm"]["holds"] is True
    assert c["regained_after_thunderstorm"]["measured"] == "lost at 32 s, regained at 40 s"
    for cid in ("table5", "no_collision", "horizon_switching", "final_error", "solve_time"):
        assert c[cid]["holds"] is True, cid
    assert c["solve_time"]["measured"] == "median 11.0 ms (both subproblems)"
    assert c["no_collision"]["command"] == "swarmpc verify runs/paper"


def test_a_failure_or_a_missing_measurement_is_said_so():
    short = summary(
        formed=[{"shape": "hexagon", "t_start": 0.0, "formed_at": 5.5}],
        formation_gaps=[],
        end_s=10.0,
        table5_violations={"total": 3},
        certificate={"certified": False},
        horizon_values=[6],
        horizon_switches=0,
    )
    c = by_id(flight_claims(short, "r"))
    assert c["hexagon_formed"]["holds"] is True
    assert (c["triangle_formed"]["holds"], c["triangle_formed"]["measured"]) == (None, "not flown")
    assert c["regained_after_thunderstorm"]["holds"] is None
    assert c["table5"]["holds"] is False and c["table5"]["measured"] == "3 violations"
    assert c["no_collision"]["holds"] is False
    assert c["horizon_switching"]["holds"] is False


def test_the_fig22_ordering_and_the_gap_claims_read_the_validation_document():
    doc = {
        "closed_loop": {
            "seeds": [0, 1],
            "fig22_ordering": {
                "holds": False,
                "order": ["pso", "apcmpio", "pio", "cmpio"],
                "mean_total_objective": {"pso": 1.0, "apcmpio": 2.0, "pio": 3.0, "cmpio": 4.0},
            },
        },
        "apcmpio": {"n_gaps": 10, "gap_median": 0.001, "gap_p95": 0.06},
    }
    c = by_id(campaign_claims(doc, "swarmpc reproduce"))
    assert c["fig22_ordering"]["holds"] is False
    assert c["fig22_ordering"]["measured"].startswith("pso 1 < apcmpio 2")
    assert c["same_instance_gap"]["holds"] is False  # p95 6 % > 5 %


def test_the_command_writes_report_md_and_reproduce_json(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = main(
        [
            "reproduce",
            "--set",
            "scenario.duration_s=4",
            # the hard rows on N_p only (the paper's own setting): the validation's IPOPT
            # reference is ~3x cheaper, and the report's form is what is checked here
            "--set",
            "mpc.safety_horizon=0",
            "--seeds",
            "1",
            "--every",
            "4",
            "--quiet",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    doc = json.loads((out / "reproduce.json").read_text())
    ids = [c["id"] for c in doc["claims"]]
    assert ids[:3] == ["hexagon_formed", "triangle_formed", "regained_after_thunderstorm"]
    assert "fig22_ordering" in ids and "same_instance_gap" in ids
    claims = by_id(doc["claims"])
    assert claims["triangle_formed"]["holds"] is None  # a 4 s flight cannot show it
    assert claims["no_collision"]["holds"] is True
    md = (out / "report.md").read_text()
    assert "| claim | paper | swarmpc | verdict | command | figure |" in md
    assert "`swarmpc reproduce --seeds 1 --every 4 --set scenario.duration_s=4" in md
    assert (out / "run" / "figures" / "top_view.png").is_file()
    assert (out / "validation" / "validation.json").is_file()
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1] == f"reproduction report: {out / 'report.md'}"
    assert printed[0].split()[:3] == ["not", "measured", "hexagon_formed"]  # 4 s < 6 s

"""The report of a safety sweep: ``safety.json`` (per family and solver, and per solver),
``safety.csv`` (one row per run) and ``safety.md`` (the table a reader checks), from the rows of
:func:`swarmpc.validation.safety_flights.safety_task`."""

from __future__ import annotations

import json
import statistics
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.results import atomic_write, json_ready
from swarmpc.validation.report import csv_text, md_table
from swarmpc.validation.safety_flights import REGAIN_WINDOW_S, SAFETY_COLUMNS


def _aggregate(rows: Sequence[dict[str, Any]], with_family: bool) -> dict[str, Any]:
    """The figures of one family and solver (or one solver over every family)."""

    # (rows journaled before the counts along the steps existed lack those keys)
    def runs_with(*keys: str) -> int:
        return sum(1 for r in rows if any(r.get(k) for k in keys))

    def total(key: str) -> int:
        return int(sum(r.get(key) or 0 for r in rows))

    def smallest(key: str) -> float | None:
        values = [r.get(key) for r in rows if isinstance(r.get(key), float)]
        return min(values) if values else None

    times = [t for r in rows for t in r["regain_times_s"]]
    failing = []
    for r in rows:
        if not r["certified"]:
            entry = {"seed": r["seed"], "check": r["first_failed_check"]}
            failing.append({"family": r["family"], **entry} if with_family else entry)
    return {
        "runs": len(rows),
        "certified": sum(1 for r in rows if r["certified"]),
        "runs_with_collision": runs_with("collisions", "collisions_along_steps"),
        "runs_with_separation_violation": runs_with(
            "separation_violations", "separation_violations_along_steps"
        ),
        "runs_with_zone_intrusion": runs_with("zone_intrusions"),
        "runs_with_table5_violation": runs_with("table5_violations"),
        "collisions": total("collisions"),
        "collisions_along_steps": total("collisions_along_steps"),
        "separation_violations": total("separation_violations"),
        "separation_violations_along_steps": total("separation_violations_along_steps"),
        "zone_intrusions": total("zone_intrusions"),
        "table5_violations": total("table5_violations"),
        "formation_regained": sum(1 for r in rows if r["formation_regained"]),
        "formation_unjudged": sum(1 for r in rows if _verdict(r) == "unjudged"),
        "manoeuvres": total("manoeuvres"),
        "uncertified_steps": total("uncertified_steps"),
        "runs_with_safety_layer": sum(
            1 for r in rows if (r.get("manoeuvres") or 0) + (r.get("uncertified_steps") or 0)
        ),
        "regain_time_median_s": statistics.median(times) if times else None,
        "min_clearance_m": smallest("min_clearance_m"),
        "min_clearance_continuous_m": smallest("min_clearance_continuous_m"),
        "min_separation_m": smallest("min_separation_m"),
        "min_separation_continuous_m": smallest("min_separation_continuous_m"),
        "errors": sum(1 for r in rows if r["error"]),
        "failing_seeds": failing,
    }


def summarise_safety(
    rows: Sequence[dict[str, Any]],
    excluded: dict[str, Sequence[int]],
    meta: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The document of ``safety.json``: ``meta``, then per solver over every family
    (``solvers``) and per family and solver (``families``), with each family's seeds and
    the seeds the generator refused."""
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    families = list(dict.fromkeys([*excluded, *(r["family"] for r in rows)]))
    doc: dict[str, Any] = dict(meta or {})
    doc["solvers"] = {
        s: _aggregate([r for r in rows if r["solver"] == s], with_family=True) for s in solvers
    }
    doc["families"] = {}
    for f in families:
        mine = [r for r in rows if r["family"] == f]
        doc["families"][f] = {
            "seeds": sorted({r["seed"] for r in mine}),
            "excluded_seeds": sorted(excluded.get(f, ())),
            "solvers": {
                s: _aggregate([r for r in mine if r["solver"] == s], with_family=False)
                for s in solvers
                if any(r["solver"] == s for r in mine)
            },
        }
    return doc


def _count_cell(entry: dict[str, Any], key: str, runs_key: str, steps_key: str = "") -> str:
    cell = f"{entry[runs_key]} / {entry[key]}"
    return f"{cell} / {entry.get(steps_key, 0)}" if steps_key else cell


def _failing_cell(failing: Sequence[dict[str, Any]]) -> str:
    if not failing:
        return "none"
    return ", ".join(
        (f"{f['family']} " if "family" in f else "") + f"{f['seed']} ({f['check']})"
        for f in failing
    )


def safety_table(doc: dict[str, Any]) -> tuple[list[str], list[list[Any]]]:
    """Header and rows of the summary table (one row per family and solver, then one per
    solver over every family; the first column is ``course`` in a sweep of course files,
    whose ``doc`` has ``courses``)."""
    header = [
        "course" if doc.get("courses") else "family",
        "solver",
        "runs",
        "certified",
        "collisions (runs / samples / steps)",
        "separation < 2 R^p (runs / samples / steps)",
        "zone intrusions (runs / samples)",
        "Table 5 (runs / samples)",
        "formation regained",
        "median time to regain (s)",
        "safety layer per flight (manoeuvres / uncertified steps, mean)",
        "failing seeds (first failing check)",
    ]

    def line(family: str, solver: str, e: dict[str, Any]) -> list[Any]:
        median = e["regain_time_median_s"]
        return [
            family,
            solver,
            e["runs"],
            e["certified"],
            _count_cell(e, "collisions", "runs_with_collision", "collisions_along_steps"),
            _count_cell(
                e,
                "separation_violations",
                "runs_with_separation_violation",
                "separation_violations_along_steps",
            ),
            _count_cell(e, "zone_intrusions", "runs_with_zone_intrusion"),
            _count_cell(e, "table5_violations", "runs_with_table5_violation"),
            _regained_cell(e),
            "-" if median is None else f"{median:.1f}",
            _safety_layer_cell(e),
            _failing_cell(e["failing_seeds"]),
        ]

    rows = [line(f, s, e) for f, fam in doc["families"].items() for s, e in fam["solvers"].items()]
    rows += [line("all", s, e) for s, e in doc["solvers"].items()]
    return header, rows


def _verdict(row: dict[str, Any]) -> str:
    """A row's formation verdict (rows without ``formation_verdict``: from the boolean)."""
    verdict = row.get("formation_verdict")
    if verdict:
        return str(verdict)
    return "regained" if row.get("formation_regained") else "open"


def _safety_layer_cell(e: dict[str, Any]) -> str:
    """Mean safety-layer manoeuvres and uncertified steps per flight (docs/safety.md)."""
    n = max(int(e["runs"]), 1)
    return f"{e.get('manoeuvres', 0) / n:.1f} / {e.get('uncertified_steps', 0) / n:.1f}"


def _regained_cell(e: dict[str, Any]) -> str:
    """``regained / judged runs``, and how many runs were too short to judge."""
    unjudged = e.get("formation_unjudged", 0)
    cell = f"{e['formation_regained']} / {e['runs'] - unjudged}"
    return cell + (f" ({unjudged} not judged)" if unjudged else "")


def write_safety_report(
    rows: Sequence[dict[str, Any]],
    out: Path,
    command: str,
    excluded: dict[str, Sequence[int]],
    meta: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``safety.csv`` (one row per run), ``safety.json`` (:func:`summarise_safety`) and
    ``safety.md`` in ``out``; returns the JSON document."""
    out.mkdir(parents=True, exist_ok=True)
    doc = summarise_safety(rows, excluded, {"command": command, **(meta or {})})
    atomic_write(out / "safety.csv", csv_text(SAFETY_COLUMNS, rows))
    atomic_write(out / "safety.json", json.dumps(json_ready(doc), indent=2) + "\n")
    refused = {f: v["excluded_seeds"] for f, v in doc["families"].items() if v["excluded_seeds"]}
    courses = doc.get("courses") or {}
    if courses:
        what = (
            "Each run is a course file (a scenario TOML, named by its stem; its own UAVs, "
            "obstacles and seed) flown in closed loop and certified by "
        )
        runs_dir = "`runs/<course>/<solver>/seed-<seed>`"
    else:
        what = (
            "Each run is a seeded course (swarmpc.framework.courses; `field`: the obstacle "
            "fields of swarmpc.framework.generator) flown in closed loop and certified by "
        )
        runs_dir = "`runs/<family>/<solver>/seed-<seed>`"
    body = [
        "# Safety sweep",
        "",
        f"Command: `{command}`",
        "",
        what + "`swarmpc verify` (re-simulation, Table 5, clearance and separation at the "
        "samples and along each step, protection zones). Counts are runs with the violation / "
        "samples in violation (for collisions and separation also / steps in violation: the "
        "motion between two samples through an obstacle, or a pair closer than 2 R^p along "
        "it; a run counts when either count is not zero); formation regained = every loss "
        "of the formation (a UAV more than 1 m from its slot horizontally) ended within its "
        "phase or at a scheduled formation change followed by the next formation, over the "
        "runs where it can be judged (a loss still open at the end of a flight that went on "
        "for less than "
        f"{REGAIN_WINDOW_S:g} s after it began, after the last obstacle detection and after "
        "the last formation change is not judged: the course does not leave the time); the "
        "median time to regain counts the losses that ended within their phase; the safety "
        "layer column is the mean number per flight of UAV-steps whose planned control was "
        "replaced by a certified manoeuvre and of UAV-steps with no certified plan; failing "
        "seeds name the first failing "
        f"check. The run directories are in {runs_dir} (with `certificate.json`).",
        "",
        md_table(*safety_table(doc)),
        "",
    ]
    if courses:
        body += ["Course files:", ""]
        body += [
            f"- `{name}`: `{c['path']}` ({c['n_uav']} UAV{'' if c['n_uav'] == 1 else 's'}, "
            f"{c['duration_s']:g} s, seed "
            f"{c['seed']})"
            for name, c in courses.items()
        ]
        body.append("")
    else:
        body += [
            "Seeds the generator refused (excluded): "
            + (", ".join(f"{f} {v}" for f, v in refused.items()) or "none"),
            "",
        ]
    errors = [r for r in rows if r["error"]]
    if errors:
        body += ["Runs that raised:", ""]
        body += [f"- {r['family']} seed {r['seed']} {r['solver']}: {r['error']}" for r in errors]
        body.append("")
    atomic_write(out / "safety.md", "\n".join(body))
    return doc

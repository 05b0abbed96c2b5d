"""``swarmpc reproduce``: every claim of the paper's section 5 that we can check, measured.

One call flies the paper's scenario with APCMPIO (seed 0) and certifies it, then runs the
validation campaign (:func:`swarmpc.validation.campaign.validate`): closed loops of PSO, PIO,
CMPIO and APCMPIO over ``seeds`` seeds (Figs. 21-22) and the same-instance comparison of
APCMPIO with IPOPT (every ``every``-th step). Each claim is a row of ``reproduce.json``
(``{"claims": [{"id", "claim", "paper", "measured", "holds", "command", "figure"}, ...]}``)
and of the table in ``report.md``; ``holds`` is True, False, or None where the measurement
does not exist (a flight that ends before the time the paper names).

The thresholds are the paper's own numbers (:data:`PAPER`), not ours; the targets we set for
ourselves (the same-instance gaps) are the parameters of :data:`GAP_TARGETS`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.figures import draw_figures
from swarmpc.framework.analysis.results import read_summary, write_results
from swarmpc.framework.control.simulator import simulate
from swarmpc.validation.campaign import positive_int, report_dir, validate
from swarmpc.validation.report import FIG22_SOLVERS

#: the paper's figures checked (section 5; Table 9 for the solve time)
PAPER = {
    "hexagon_formed_s": 6.0,  # Fig. 9: the hexagon is formed by 6 s
    "triangle_formed_s": 18.0,  # Fig. 9: the triangle by 18 s (change at 15 s)
    "regained_after_thunderstorm_s": 42.0,  # Figs. 9-10: formation regained by 42 s
    "solve_time_per_uav_step_s": (0.14, 0.23),  # Table 9
    "horizon_long": 6,  # Table 8 / eq. 23
    "horizon_short": 3,
}
#: our targets for the same-instance gap of APCMPIO to the best known cost (fraction)
GAP_TARGETS = {"median": 0.005, "p95": 0.05}
Progress = Callable[[str], None]


def _claim(
    cid: str,
    claim: str,
    paper: Any,
    measured: Any,
    holds: bool | None,
    command: str,
    figure: str = "",
) -> dict[str, Any]:
    return {
        "id": cid,
        "claim": claim,
        "paper": paper,
        "measured": measured,
        "holds": holds,
        "command": command,
        "figure": figure,
    }


def _formed(summary: dict[str, Any], shape: str) -> float | None:
    for phase in summary.get("formed", []):
        if phase["shape"] == shape:
            return phase["formed_at"]
    return None


def flight_claims(summary: dict[str, Any], run_dir: str) -> list[dict[str, Any]]:
    """The claims read from one flight's ``summary.json`` (formation times, Table 5, safety,
    N_p switching, final error, solve time)."""
    cmd = "swarmpc run"
    verify = f"swarmpc verify {run_dir}"
    out = []
    ended = summary.get("end_s", 0.0)
    for shape, key, text in (
        (
            "hexagon",
            "hexagon_formed_s",
            "hexagon formed by 6 s (every UAV within 1 m of its slot, top view)",
        ),
        ("triangle", "triangle_formed_s", "triangle formed by 18 s (change at 15 s)"),
    ):
        at, limit = _formed(summary, shape), PAPER[key]
        if at is not None:
            measured, holds = f"{at:g} s", at <= limit
        elif ended >= limit:
            measured, holds = "never", False
        else:  # the flight ended before the paper's time: nothing to judge
            measured, holds = "not flown", None
        out.append(
            _claim(
                f"{shape}_formed",
                text,
                f"{limit:g} s",
                measured,
                holds,
                cmd,
                "top_view.png (Fig. 9)",
            )
        )
    storm = [
        g
        for g in summary.get("formation_gaps", [])
        if any("thunderstorm" in name for name in g.get("obstacles", []))
    ]
    limit = PAPER["regained_after_thunderstorm_s"]
    if storm:
        back = storm[-1]["regained_at"]
        measured = f"lost at {storm[-1]['lost_at']:g} s, regained at " + (
            "never" if back is None else f"{back:g} s"
        )
        holds = back is not None and back <= limit
    else:
        measured = "never lost" if ended >= limit else "not flown"
        holds = True if ended >= limit else None
    out.append(
        _claim(
            "regained_after_thunderstorm",
            "formation regained after the thunderstorm areas by 42 s",
            f"{limit:g} s",
            measured,
            holds,
            cmd,
            "errors.png (Fig. 19)",
        )
    )
    t5 = summary["table5_violations"]["total"]
    out.append(
        _claim(
            "table5",
            "Table 5 bounds and rate limits respected at every step",
            "0 violations",
            f"{t5} violations",
            t5 == 0,
            verify,
            "states.png, rates.png (Figs. 12-17)",
        )
    )
    cert = summary["certificate"]
    out.append(
        _claim(
            "no_collision",
            "no collision with an obstacle or another UAV",
            "none",
            f"{summary['collisions']} steps through an obstacle, min separation along steps "
            f"{summary['min_separation_along_steps_m']:.3f} m; "
            + ("CERTIFIED" if cert["certified"] else "NOT CERTIFIED"),
            bool(cert["certified"]),
            verify,
            "view_3d.png (Fig. 11)",
        )
    )
    values = summary.get("horizon_values", [])
    long_, short = PAPER["horizon_long"], PAPER["horizon_short"]
    out.append(
        _claim(
            "horizon_switching",
            "N_p switches between the long and the short horizon when obstacles are detected",
            f"{long_} and {short}",
            f"{' and '.join(str(v) for v in values)} ({summary['horizon_switches']} switches)",
            len(values) == 2 and summary["horizon_switches"] > 0,
            cmd,
            "horizon.png (Fig. 18)",
        )
    )
    final = summary["formation_error_xy_final_m"]
    out.append(
        _claim(
            "final_error",
            "the position error goes to 0 at the end of the mission",
            "-> 0",
            f"{final:.2f} m (largest horizontal slot error at the last sample)",
            final <= 1.0,
            cmd,
            "errors.png (Fig. 19)",
        )
    )
    lo, hi = PAPER["solve_time_per_uav_step_s"]
    st = summary.get("solve_time_median_s")
    out.append(
        _claim(
            "solve_time",
            "solve time per UAV per step (Table 9)",
            f"{1e3 * lo:g}-{1e3 * hi:g} ms",
            "n/a" if st is None else f"median {1e3 * st:.1f} ms (both subproblems)",
            None if st is None else st <= hi,
            cmd,
            "solve_time.png (Fig. 20)",
        )
    )
    return out


def campaign_claims(doc: dict[str, Any], command: str) -> list[dict[str, Any]]:
    """The claims read from a validation document: the Fig. 22 ordering and the
    same-instance gaps of APCMPIO to the best known cost."""
    out = []
    ordering = doc["closed_loop"].get("fig22_ordering")
    if ordering:
        means = ordering["mean_total_objective"]
        order = ordering["order"]
        seeds = len(doc["closed_loop"]["seeds"])
        out.append(
            _claim(
                "fig22_ordering",
                "APCMPIO has the lowest total objective of PSO, PIO, CMPIO and APCMPIO",
                "APCMPIO < CMPIO, PIO, PSO",
                " < ".join(f"{n} {means[n]:.6g}" for n in order) + f" (means of {seeds} seeds)",
                order[0] == "apcmpio",
                command,
                "validation/total_objective.png (Fig. 22)",
            )
        )
    entry = doc.get("apcmpio")
    if entry and entry.get("n_gaps"):
        med, p95 = entry["gap_median"], entry["gap_p95"]
        out.append(
            _claim(
                "same_instance_gap",
                "APCMPIO reaches the optimum of the same MPC instances (not claimed by the "
                "paper: our target, median <= 0.5 %, p95 <= 5 % of the free part's cost)",
                "-",
                f"median {100 * med:.3g} %, p95 {100 * p95:.3g} % over {entry['n_gaps']} instances",
                med <= GAP_TARGETS["median"] and p95 <= GAP_TARGETS["p95"],
                command,
                "validation/gap_distribution.png",
            )
        )
    return out


def verdict(holds: bool | None) -> str:
    """``holds``, ``does not hold`` or ``not measured``."""
    return {True: "holds", False: "does not hold", None: "not measured"}[holds]


def write_reproduction(out: Path, claims: Sequence[dict[str, Any]], meta: dict[str, Any]) -> None:
    """``reproduce.json`` and ``report.md`` of a reproduction."""
    doc = {"claims": list(claims), "meta": meta}
    (out / "reproduce.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    lines = [
        "# Reproducing section 5 of the paper",
        "",
        f"Command: `{meta['command']}`" if meta.get("command") else "",
        "",
        f"Scenario `{meta['scenario']}`; the flight: `{meta['run_dir']}` (APCMPIO, seed 0); "
        f"the solver comparison: `{meta['validation_dir']}`. "
        f"{sum(c['holds'] is True for c in claims)} of {len(claims)} claims hold.",
        "",
        "| claim | paper | swarmpc | verdict | command | figure |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in claims:
        lines.append(
            f"| {c['claim']} | {c['paper']} | {c['measured']} | {verdict(c['holds'])} | "
            f"`{c['command']}` | {c['figure']} |"
        )
    (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def reproduce(
    scenario: Any,
    *,
    out: str | Path,
    seeds: int = 3,
    every: int = 10,
    executor: Any = None,
    executor_description: str | None = None,
    command: str = "",
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Measure every checkable claim of section 5 on ``scenario`` (the paper's).

    Parameters
    ----------
    scenario
        The paper's scenario (``load_scenario(None)``), possibly with ``--set`` changes.
    out
        Directory: ``run/`` (the APCMPIO flight with its figures), ``validation/`` (the
        solver comparison), ``reproduce.json`` and ``report.md``.
    seeds
        Closed-loop seeds per solver for Figs. 21-22 (>= 1).
    every
        Same-instance comparison on every ``every``-th step (>= 1).
    executor, executor_description, progress
        As for :func:`swarmpc.validation.campaign.validate`.
    command
        The command line quoted in ``report.md``.

    Returns
    -------
    dict
        The ``reproduce.json`` document.
    """
    positive_int(seeds, "seeds")
    positive_int(every, "every")
    out = report_dir(out)
    say = progress or (lambda _message: None)
    t0 = time.perf_counter()
    say(f"flying {scenario.name} with apcmpio, seed 0")
    run = simulate(scenario, solver_name="apcmpio", seed=0)
    run_dir = write_results(run, out / "run")
    draw_figures(run_dir)
    summary = read_summary(run_dir)
    say("comparing the solvers (closed loops and same instances)")
    doc = validate(
        scenario,
        solvers=list(FIG22_SOLVERS),
        out=out / "validation",
        seeds=seeds,
        every=every,
        executor=executor,
        executor_description=executor_description,
        command=command,
        progress=say,
    )
    claims = flight_claims(summary, str(run_dir)) + campaign_claims(doc, command or "")
    meta = {
        "scenario": scenario.name,
        "command": command,
        "run_dir": str(run_dir),
        "validation_dir": str(out / "validation"),
        "seeds": seeds,
        "every": every,
        "wall_time_s": time.perf_counter() - t0,
    }
    write_reproduction(out, claims, meta)
    return {"claims": claims, "meta": meta}

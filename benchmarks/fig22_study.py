"""The paper's Fig. 22 comparison (PSO, PIO, CMPIO, APCMPIO) in closed loop, per decomposition,
and its sensitivity to the PIO settings.

Part 1 (``--seeds``, default 20, the paper's protocol): every solver of ``--solvers`` flies the
paper mission with seeds 0 .. N-1 in each decomposition of :data:`DECOMPOSITIONS` (the
semi-decoupled solve in the default order ``z_xy``, in the paper's order ``xy_z``, and the
coupled problem). Part 2 (``--sensitivity-seeds``, default 3): the same solvers in the default
decomposition with one PIO setting changed at a time (:data:`SENSITIVITY`: population,
iterations of both phases, APCMPIO's mutation probability p_m and its inertia range omega).

Each flight is judged as ``swarmpc reproduce`` judges it: the closed-loop total objective (the
cost of eqs. 21-22 of every applied plan, summed over steps and UAVs), hexagon and triangle
formed (top view, 1 m), certified by ``verify``. Prints per (variant, solver) the median,
[min, max] and the spread ratio (max - min over the median) of the total objective, and the
ranking of the solvers by median; ``--out DIR`` also writes ``DIR/fig22_study.json`` and
``DIR/report.md``.

Usage::

    python benchmarks/fig22_study.py [--seeds 20] [--sensitivity-seeds 3]
        [--solvers pso,pio,cmpio,apcmpio] [--decompositions z_xy,xy_z,coupled]
        [--workers 2] [--out docs/fig22]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import time
from pathlib import Path
from typing import Any

import numpy as np

#: part 1: decomposition name -> scenario overrides
DECOMPOSITIONS: dict[str, list[str]] = {
    "semi z_xy (default)": [],
    "semi xy_z (paper's order)": ["mpc.semi_order=xy_z"],
    "coupled": ["mpc.decoupling=coupled"],
}

#: the short names of ``--decompositions``
DECOMPOSITION_KEYS: dict[str, str] = {
    "z_xy": "semi z_xy (default)",
    "xy_z": "semi xy_z (paper's order)",
    "coupled": "coupled",
}

#: part 2: setting name -> (scenario overrides of the solver options, solvers they apply to;
#: None = every solver of the run)
SENSITIVITY: dict[str, tuple[list[str], tuple[str, ...] | None]] = {
    "population 25": (["solver.options.population=25"], None),
    "population 100": (["solver.options.population=100"], None),
    "iterations 25 + 5": (
        ["solver.options.iterations_phase1=25", "solver.options.iterations_phase2=5"],
        ("pio", "cmpio", "apcmpio"),
    ),
    "iterations 100 + 20": (
        ["solver.options.iterations_phase1=100", "solver.options.iterations_phase2=20"],
        ("pio", "cmpio", "apcmpio"),
    ),
    "p_m 0.02": (["solver.options.mutation_probability=0.02"], ("apcmpio",)),
    "p_m 0.2": (["solver.options.mutation_probability=0.2"], ("apcmpio",)),
    "omega 0.5-1.0": (
        ["solver.options.omega_min=0.5", "solver.options.omega_max=1.0"],
        ("apcmpio",),
    ),
    "omega 1.0-2.0": (
        ["solver.options.omega_min=1.0", "solver.options.omega_max=2.0"],
        ("apcmpio",),
    ),
}


def fly(variant: str, overrides: list[str], solver: str, seed: int) -> dict[str, Any]:
    """One paper mission with ``overrides``, driven by ``solver`` with ``seed``
    (``semi_decoupled.judged_flight``, run from this directory)."""
    from semi_decoupled import judged_flight

    return {"variant": variant, **judged_flight(overrides, solver, seed)}


def _fly(task: tuple[str, list[str], str, int]) -> dict[str, Any]:
    return fly(*task)


def stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Median, range and spread ratio of the total objective of ``rows``; formation medians."""
    if not rows:
        return {"seeds": 0}
    j = np.array([r["total_objective"] for r in rows], dtype=float)
    med = float(np.median(j))

    def median_of(key: str) -> float | None:
        got = [r[key] for r in rows if r[key] is not None]
        return float(np.median(got)) if got else None

    def shown(value: float | None) -> str:
        return "never" if value is None else f"{value:g}"

    return {
        "seeds": len(rows),
        "median": med,
        "min": float(j.min()),
        "max": float(j.max()),
        "spread_ratio": float((j.max() - j.min()) / med) if med else float("nan"),
        "hexagon_s": shown(median_of("hexagon_s")),
        "triangle_s": shown(median_of("triangle_s")),
        "certified": sum(r["certified"] for r in rows),
    }


def table(rows: list[dict[str, Any]], variants: list[str], solvers: list[str]) -> list[str]:
    """Markdown lines: one row per (variant, solver), the ranking per variant."""
    out = [
        "| variant | solver | seeds | total objective median | [min, max] | spread (max-min)/median"
        " | hexagon s | triangle s | certified | rank |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for v in variants:
        per = {
            s: stats([r for r in rows if r["variant"] == v and r["solver"] == s]) for s in solvers
        }
        per = {s: st for s, st in per.items() if st["seeds"]}
        rank = {s: i + 1 for i, s in enumerate(sorted(per, key=lambda s: per[s]["median"]))}
        for s, st in per.items():
            out.append(
                f"| {v} | {s} | {st['seeds']} | {st['median']:.6g} | [{st['min']:.6g}, "
                f"{st['max']:.6g}] | {st['spread_ratio']:.3g} | {st['hexagon_s']} | "
                f"{st['triangle_s']} | {st['certified']}/{st['seeds']} | {rank[s]} |"
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--sensitivity-seeds", type=int, default=3)
    ap.add_argument("--solvers", default="pso,pio,cmpio,apcmpio")
    ap.add_argument(
        "--decompositions",
        default=",".join(DECOMPOSITION_KEYS),
        help="part 1: comma-separated decompositions of z_xy, xy_z, coupled (default: all)",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--report-only",
        action="store_true",
        help="write the report from the flights already in --out (a run stopped early)",
    )
    a = ap.parse_args()
    if a.report_only and not a.out:
        ap.error("--report-only needs --out")
    solvers = [s.strip() for s in a.solvers.split(",") if s.strip()]
    chosen = [d.strip() for d in a.decompositions.split(",") if d.strip()]
    unknown = [d for d in chosen if d not in DECOMPOSITION_KEYS]
    if unknown or not chosen:
        ap.error(f"--decompositions: unknown {unknown} (allowed: {', '.join(DECOMPOSITION_KEYS)})")
    decompositions = {DECOMPOSITION_KEYS[d]: DECOMPOSITIONS[DECOMPOSITION_KEYS[d]] for d in chosen}
    # seed-major order (the sensitivity seeds of every variant first, then the remaining
    # seeds of the decompositions): a run stopped early leaves every cell with the same seeds
    tasks: list[tuple[str, list[str], str, int]] = []
    for seed in range(max(a.seeds, a.sensitivity_seeds)):
        if seed < a.seeds:
            tasks += [(v, ov, s, seed) for v, ov in decompositions.items() for s in solvers]
        if seed < a.sensitivity_seeds:
            for v, (ov, only) in SENSITIVITY.items():
                tasks += [(v, ov, s, seed) for s in solvers if only is None or s in only]
    tasks.sort(key=lambda t: t[3] >= a.sensitivity_seeds)  # stable: sensitivity seeds first
    # every flight is appended to DIR/flights.jsonl as it lands; a rerun with the same --out
    # flies only the flights that are not there yet (a flight is a pure function of its task)
    done: dict[tuple[str, str, int], dict[str, Any]] = {}
    log = Path(a.out) / "flights.jsonl" if a.out else None
    if log is not None:
        log.parent.mkdir(parents=True, exist_ok=True)
        if log.exists():
            for line in log.read_text(encoding="utf-8").splitlines():
                r = json.loads(line)
                done[(r["variant"], r["solver"], r["seed"])] = r
    todo = [] if a.report_only else [t for t in tasks if (t[0], t[2], t[3]) not in done]
    t0 = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(a.workers) as pool:
        for r in pool.imap_unordered(_fly, todo, chunksize=1):
            done[(r["variant"], r["solver"], r["seed"])] = r
            print(
                f"{len(done)}/{len(tasks)} {r['variant']} {r['solver']} seed {r['seed']}: "
                f"{r['total_objective']:.6g} ({r['wall_s']:.0f} s)",
                flush=True,
            )
            if log is not None:
                with log.open("a", encoding="utf-8") as fh:
                    fh.write(json.dumps(r) + "\n")
    wall = time.perf_counter() - t0
    rows = [done[key] for t in tasks if (key := (t[0], t[2], t[3])) in done]
    # a sensitivity row compares with the default decomposition's rows on the same seeds
    base = list(DECOMPOSITIONS)[0]
    ref = [r for r in rows if r["variant"] == base and r["seed"] < a.sensitivity_seeds]
    sens = []
    for v, (_, only) in SENSITIVITY.items():
        sens += [r for r in rows if r["variant"] == v]
        sens += [{**r, "variant": v} for r in ref if only is not None and r["solver"] not in only]
    lines = [
        "# Fig. 22 study: PSO, PIO, CMPIO, APCMPIO in closed loop",
        "",
        f"Command: `python benchmarks/fig22_study.py --seeds {a.seeds} --sensitivity-seeds "
        f"{a.sensitivity_seeds} --solvers {','.join(solvers)} --decompositions "
        f"{','.join(chosen)} --workers {a.workers}"
        + (f" --out {a.out}`" if a.out else "`")
        + f" (wall time of the last invocation {wall:.0f} s); {len(rows)} of {len(tasks)} "
        "flights (the seeds column counts each cell's).",
        "",
        f"## Decompositions (seeds 0-{a.seeds - 1})",
        "",
        *table(rows, list(decompositions), solvers),
    ]
    if a.sensitivity_seeds > 0:
        lines += [
            "",
            f"## Sensitivity (default decomposition, seeds 0-{a.sensitivity_seeds - 1}; a solver "
            "a setting does not apply to keeps its default-setting flights)",
            "",
            *table(
                ref and [{**r, "variant": "paper settings"} for r in ref],
                ["paper settings"],
                solvers,
            ),
            *table(sens, list(SENSITIVITY), solvers)[2:],
        ]
    print("\n".join(lines))
    if a.out:
        out = Path(a.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
        doc = {"seeds": a.seeds, "sensitivity_seeds": a.sensitivity_seeds, "rows": rows}
        (out / "fig22_study.json").write_text(json.dumps(doc, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()

"""Safety sweeps: communication faults, and seeded courses certified run by run.

Fault sweep (``swarmpc validate --faults``)
    The scenario (default: the paper's) flown with ``packet_loss`` in ``losses``,
    ``delay_steps`` in ``delays`` and ``position_noise_m`` in ``noises`` (every combination;
    the other ``[faults]`` keys, e.g. the margins, are the scenario's;
    :mod:`swarmpc.framework.mission.faults`), one run per cell: min separation and
    separation violations (pairs closer than 2 R^p) at the samples and along the steps,
    collisions (steps whose segment enters an obstacle), Table 5 violations, all on the
    true states, the formation error (mean and final, horizontal)
    and the steps without a plan that holds every hard row, against loss rate, delay and
    noise, with a figure.

Safety sweep (``swarmpc sweep safety``, ``python -m swarmpc.validation.sweeps safety``)
    Seeded courses of each family (:mod:`swarmpc.framework.io.courses`; ``field``: the obstacle
    fields of :mod:`swarmpc.framework.io.generator`, N UAVs and M obstacles, 30 s) flown by each
    solver in closed loop, written as result directories and certified with
    :func:`swarmpc.framework.analysis.verify.verify_result`; a seed whose course the generator
    cannot place is excluded and listed (``--seeds N`` flies the first N seeds it accepts). Per
    family and solver: runs, certified runs, collisions, separation violations, protection-zone
    intrusions, Table 5 violations, formation regained (and the median time to regain), and
    the failing seeds with the first failing check (``safety.json``, ``safety.csv``,
    ``safety.md``).

    ``--courses``: hand-written course files (:class:`CourseFile`, :func:`course_files`)
    instead of the families, each flown with its own UAVs, obstacles and seed and reported
    under its file's stem (in place of the family), with the same columns and certificate.

Every run is an independent task on a :class:`concurrent.futures.Executor`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path
from typing import Any

from swarmpc.cli import main as swarmpc_main
from swarmpc.framework.analysis.metrics import run_metrics
from swarmpc.framework.analysis.results import atomic_write, json_ready, read_summary, write_results
from swarmpc.framework.analysis.verify import verify_result, write_certificate
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError, PluginError
from swarmpc.framework.core.schema import check_count
from swarmpc.framework.io.courses import MAX_COURSE_UAVS, CourseParams, course_table
from swarmpc.framework.io.generator import MAX_OBSTACLES, GeneratorParams, generate_scenario
from swarmpc.framework.io.scenario import load_scenario, scenario_from_table
from swarmpc.framework.mission.faults import FaultSettings
from swarmpc.validation.executors import SerialExecutor
from swarmpc.validation.journal import Journal
from swarmpc.validation.report import csv_text, md_table

LOSSES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)
DELAYS = (0, 1, 2, 3, 4)
NOISES = (0.0,)
FAULT_COLUMNS = (
    "packet_loss",
    "delay_steps",
    "position_noise_m",
    "min_separation_m",
    "separation_violations",
    "min_separation_along_steps_m",
    "separation_violations_along_steps",
    "collisions",
    "min_clearance_m",
    "table5_violations",
    "formation_error_mean_m",
    "formation_error_final_m",
    "infeasible_steps",
    "plans_lost",
    "plans_sent",
)
#: families of the safety sweep: the course families and the generator's obstacle fields
SAFETY_FAMILIES = ("forest", "walls", "urban", "movers", "mixed", "field")
#: mission length (s) of a ``field`` when the sweep gives none
FIELD_DURATION_S = 30.0
#: a family whose generator refuses more than this many seeds per seed flown is an error
MAX_REFUSED_SHARE = 10
SAFETY_COLUMNS = (
    "family",
    "seed",
    "solver",
    "certified",
    "first_failed_check",
    "collisions",
    "separation_violations",
    "zone_intrusions",
    "table5_violations",
    "min_clearance_m",
    "min_clearance_continuous_m",
    "min_separation_m",
    "formation_losses",
    "formation_regained",
    "formation_verdict",
    "regain_time_median_s",
    "manoeuvres",
    "uncertified_steps",
    "infeasible_steps",
    "steps",
    "wall_time_s",
    "directory",
    "error",
)


def _metrics(run: Any) -> dict[str, Any]:
    m = run_metrics(run)
    f = m.safety
    return {
        "min_separation_m": f.min_separation_m,
        "separation_violations": f.separation_violations,
        "min_separation_along_steps_m": f.min_separation_along_steps_m,
        "separation_violations_along_steps": f.separation_violations_along_steps,
        "collisions": f.collisions,
        "min_clearance_m": f.min_clearance_m,
        "table5_violations": f.table5_violations["total"],
        "formation_error_mean_m": m.formation_error_xy_mean_m,
        "formation_error_final_m": m.formation_error_xy_final_m,
        "infeasible_steps": int(sum(1 for row in run.status for s in row if s != "ok")),
    }


def fault_task(scenario: Any, loss: float, delay: int, noise: float, seed: int) -> dict:
    """One closed-loop run of ``scenario`` over a faulty channel (the scenario's other
    ``[faults]`` keys kept)."""
    faults = dataclasses.replace(
        scenario.faults, packet_loss=loss, delay_steps=delay, position_noise_m=noise, seed=seed
    )
    run = simulate(dataclasses.replace(scenario, faults=faults))
    comm = run.comm or {"sent": 0, "lost": 0}
    row = {"packet_loss": loss, "delay_steps": delay, "position_noise_m": noise}
    row.update(_metrics(run))
    row.update({"plans_lost": comm["lost"], "plans_sent": comm["sent"]})
    return row


def fault_sweep(
    scenario: Any,
    *,
    losses: Sequence[float] = LOSSES,
    delays: Sequence[int] = DELAYS,
    noises: Sequence[float] = NOISES,
    seed: int = 0,
    executor: Executor | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`fault_task` over the noise x loss x delay grid (in that order).

    Parameters
    ----------
    scenario
        The scenario flown in every cell.
    losses, delays, noises
        Packet-loss rates in [0, 1], delays (samples, >= 0) and position-noise standard
        deviations (m, >= 0).
    seed
        Seed of the fault draws.
    executor
        Runs the cells (None: one after the other in this process).
    """
    cells = [(float(p), int(d), float(s)) for s in noises for p in losses for d in delays]
    for p, d, s in cells:
        if not 0.0 <= p <= 1.0:
            raise ConfigurationError(f"must be in [0, 1], got {p}", "losses")
        if d < 0:
            raise ConfigurationError(f"must be >= 0, got {d}", "delays")
        if not s >= 0:
            raise ConfigurationError(f"must be >= 0, got {s}", "noises")
    args = ([scenario] * len(cells), [c[0] for c in cells], [c[1] for c in cells])
    rest = ([c[2] for c in cells], [seed] * len(cells))
    if executor is None:
        return [fault_task(*a) for a in zip(*args, *rest, strict=True)]
    return list(executor.map(fault_task, *args, *rest))


# --------------------------------------------------------------------------- reports
def _margin_lines(scenario: Any, noises: Sequence[float]) -> list[str]:
    """The margin rules of :mod:`swarmpc.framework.mission.faults` with the scenario's numbers."""
    f = getattr(scenario, "faults", None) or FaultSettings()
    model, dt = scenario.model, scenario.dt
    rule = dataclasses.replace(f, position_noise_m=0.0).margin_rule(model, dt)
    a_max, c_max = rule.a_max, rule.c_max
    ages = range(0, 6)
    lines = [
        "## Margins (`swarmpc.framework.faults`)",
        "",
        f"Channel rules: `launch_exchange = {str(f.launch_exchange).lower()}`, "
        f"`priority_hold_m = {f.priority_hold_m:g}`, `mutual_margin = {f.mutual_margin!r}` "
        "(docs/safety.md). "
        f"Stale plans: `stale_margin = {f.stale_margin!r}`, "
        f"`stale_margin_cap_m = {f.stale_margin_cap_m:g}`, `margin_growth = "
        f"{f.margin_growth!r}`. The receiver's position at k + 1 is fixed by its state at k "
        "(eq. 3), so the first separation row its control acts on (the step k + 1 -> k + 2) "
        "faces a plan a samples old n = a + 2 samples after it was made; the sender flew its "
        "first command, then may have re-planned: with |w(k+1) - w(k)| <= a_max tau "
        f"(a_max = hypot(dv_max, v_max dpsi_max, dlambda_max) = {a_max:.2f} m/s^2) and "
        f"|w - w'| <= c_max = hypot(2 v_max, lambda_max - lambda_min) = {c_max:.1f} m/s "
        "(Table 5, eq. 5) it is within D_reach(n) = tau sum_{l=2}^{n-1} min(c_max, a_max tau "
        "(l - 1)) of the constant-velocity continuation of its plan, plus the plan's own "
        "deviation from that continuation (its accelerations and the extrapolation).",
        "",
        md_table(
            ["plan age (samples)", *[str(a) for a in ages]],
            [["D_reach(a + 2) (m)", *[f"{rule.reach(a + 2):.2f}" for a in ages]]],
        ),
        "",
        "Noise (per-axis bound E = noise_bound_sigmas sigma, "
        f"noise_bound_sigmas = {f.noise_bound_sigmas:g}; the simulated noise is clipped there): "
        "the controllers plan with R^p + sqrt(3) E (own position: obstacles, workspace, and "
        "twice in the separation: own error and the offset of a received plan) plus "
        "E sqrt(2 + g(n)^2) per plan (the sender's error when it planned, g(n) = |1 - (n - 1) "
        "tau^2 / beta_z|), and with the limits of eq. 3 tightened: x, y errors do not enter v, "
        "psi or lambda; a z error e enters the vertical rate as e / beta_z and lambda(k+1) as "
        "e tau / beta_z, so dlambda_max' = dlambda_max - E / beta_z and lambda_max' = "
        "lambda_max - E tau / beta_z (lambda_min' likewise).",
        "",
    ]
    rows = []
    for s in noises:
        if s <= 0:
            continue
        fs = dataclasses.replace(f, position_noise_m=float(s), delay_steps=0)
        m, st = fs.controller_view(model, scenario.mpc, dt)
        e = fs.noise_bound_m
        sender = fs.margin_rule(model, dt).noise(0)
        rows.append(
            [
                f"{s:g}",
                f"{e:.2f}",
                f"{st.protection_radius:.2f}",
                f"{sender:.2f}",
                f"{m.dlambda_max:.2f}",
                f"[{m.lambda_min:.2f}, {m.lambda_max:.2f}]",
                f"{math.degrees(m.dpsi_max):g} / {m.dv_max:g}",
            ]
        )
    if rows:
        lines += [
            md_table(
                [
                    "noise sigma (m)",
                    "E (m)",
                    "planned R^p (m)",
                    "sender noise margin, a = 0 (m)",
                    "dlambda_max' (m/s^2)",
                    "lambda bounds' (m/s)",
                    "dpsi_max (deg/s) / dv_max (m/s^2), unchanged",
                ],
                rows,
            ),
            "",
        ]
    return lines


def write_fault_report(
    rows: Sequence[dict], out: Path, command: str, rp: float, scenario: Any = None
) -> Path:
    """``faults.csv``, ``faults.png`` and ``faults.md`` in ``out``.

    Parameters
    ----------
    rows
        Rows of :func:`fault_sweep`.
    out
        Report directory (created).
    command
        The command line quoted in the report.
    rp
        R^p (m) of the scenario: separation is violated below 2 R^p.
    scenario
        The scenario swept; when given, the report lists its margin rules and numbers.
    """
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "faults.csv", csv_text(FAULT_COLUMNS, rows))
    _fault_figure(rows, out / "faults.png", rp)
    ok = [
        r
        for r in rows
        if r["separation_violations"] == 0
        and r["separation_violations_along_steps"] == 0
        and r["collisions"] == 0
        and r["table5_violations"] == 0
    ]
    noises = sorted({float(r["position_noise_m"]) for r in rows})
    body = [
        "# Communication-fault sweep",
        "",
        f"Command: `{command}`",
        "",
        f"One closed-loop run per cell; separation is violated below 2 R^p = {2 * rp:g} m, "
        "at the samples and along each step (closed form). Separation, clearance (collisions: "
        "steps whose segment enters an obstacle) and Table 5 are measured on the true states. "
        f"{len(ok)} of {len(rows)} cells keep separation >= 2 R^p at the samples and along "
        "the steps with 0 collisions and 0 Table 5 violations.",
        "",
        md_table(
            [
                "noise (m)",
                "loss",
                "delay (steps)",
                "min separation at the samples / along steps (m)",
                "separation violations (samples / steps)",
                "collisions",
                "min clearance (m)",
                "Table 5 violations",
                "formation error mean / final (m)",
                "steps without a feasible plan",
                "plans lost",
            ],
            [
                [
                    f"{r['position_noise_m']:g}",
                    f"{r['packet_loss']:g}",
                    r["delay_steps"],
                    f"{r['min_separation_m']:.2f} / {r['min_separation_along_steps_m']:.2f}",
                    f"{r['separation_violations']} / {r['separation_violations_along_steps']}",
                    r["collisions"],
                    f"{r['min_clearance_m']:.2f}",
                    r["table5_violations"],
                    f"{r['formation_error_mean_m']:.2f} / {r['formation_error_final_m']:.2f}",
                    r.get("infeasible_steps", ""),
                    f"{r['plans_lost']} / {r['plans_sent']}",
                ]
                for r in rows
            ],
        ),
        "",
        "![fault sweep](faults.png)",
        "",
    ]
    if scenario is not None:
        body += _margin_lines(scenario, noises)
    atomic_write(out / "faults.md", "\n".join(body))
    return out / "faults.md"


def _fault_figure(rows: Sequence[dict], path: Path, rp: float) -> None:
    """Min separation and mean formation error against loss, one line per delay, one
    column per noise level."""
    import matplotlib  # deferred: matplotlib (heavy)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # deferred: matplotlib (heavy)

    delays = sorted({r["delay_steps"] for r in rows})
    noises = sorted({float(r["position_noise_m"]) for r in rows})
    fig, axes = plt.subplots(
        2, len(noises), figsize=(3.6 * len(noises) + 1.0, 6.4), squeeze=False, sharey="row"
    )
    for c, s in enumerate(noises):
        for d in delays:
            mine = sorted(
                (r for r in rows if r["delay_steps"] == d and float(r["position_noise_m"]) == s),
                key=lambda r: r["packet_loss"],
            )
            x = [r["packet_loss"] for r in mine]
            axes[0, c].plot(x, [r["min_separation_m"] for r in mine], "o-", label=f"delay {d}")
            axes[1, c].plot(x, [r["formation_error_mean_m"] for r in mine], "o-")
        axes[0, c].axhline(2 * rp, color="k", ls="--", lw=1, label="2 R^p")
        axes[0, c].set_title(f"position noise {s:g} m")
        axes[1, c].set_xlabel("packet loss probability")
        for ax in axes[:, c]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("min separation (m)")
    axes[1, 0].set_ylabel("mean horizontal formation error (m)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- safety sweep


@dataclasses.dataclass(frozen=True)
class SafetyCase:
    """The courses of one family in a safety sweep (every seed flies the same options).

    Attributes
    ----------
    family
        One of :data:`SAFETY_FAMILIES`.
    n_uav
        Number of UAVs.
    duration_s
        Mission length (s); None: each course's own length (``field``: 30 s).
    n_obstacles
        Obstacles of a ``field`` (the other families place their own).
    overrides
        ``--set`` overrides (``"mpc.coordination=synchronous"``) applied to every course.
    label
        The name of the courses in the report and in ``runs/`` (:attr:`name`); empty: the
        family (a sweep over several swarm sizes labels each, e.g. ``forest-12uav``).
    """

    family: str
    n_uav: int
    duration_s: float | None = None
    n_obstacles: int = 6
    overrides: tuple[str, ...] = ()
    label: str = ""

    @property
    def name(self) -> str:
        """The courses' name in the report: :attr:`label`, else the family."""
        return self.label or self.family

    def check(self) -> None:
        """Refuse a bad family, swarm size or duration (ConfigurationError naming the option)
        before any seed is tried, so that a refused seed can only be a course the generator
        cannot place."""
        if self.family not in SAFETY_FAMILIES:
            raise ConfigurationError(
                f"unknown family {self.family!r} (allowed: {', '.join(SAFETY_FAMILIES)})",
                "--families",
            )
        duration = {} if self.duration_s is None else {"duration_s": self.duration_s}
        try:
            if self.family == "field":
                check_count(self.n_uav, "--uavs", 1, 1000)
                check_count(self.n_obstacles, "--obstacles", 0, MAX_OBSTACLES)
                GeneratorParams(**duration)
            else:
                check_count(self.n_uav, "--uavs", 1, MAX_COURSE_UAVS)
                CourseParams(**duration)
        except ConfigurationError as exc:
            option = "--duration" if exc.path == "duration_s" else exc.path
            raise ConfigurationError(exc.reason, option) from None

    def table(self, seed: int) -> dict[str, Any]:
        """The TOML-shaped table of the course of ``seed`` (ConfigurationError when the
        generator cannot place it)."""
        if self.family == "field":
            duration = FIELD_DURATION_S if self.duration_s is None else self.duration_s
            return generate_scenario(self.n_uav, self.n_obstacles, seed, duration_s=duration)

        duration = {} if self.duration_s is None else {"duration_s": self.duration_s}
        return course_table(self.family, self.n_uav, seed, **duration)

    def scenario(self, seed: int) -> Any:
        """The loaded scenario of ``seed``, :attr:`overrides` applied (the loader's
        ConfigurationError otherwise)."""
        where = f"{self.family} course, seed {seed}"
        return scenario_from_table(self.table(seed), where, self.overrides)


@dataclasses.dataclass(frozen=True)
class CourseFile:
    """A hand-written course (a scenario TOML file) in a safety sweep (``--courses``).

    It stands where a :class:`SafetyCase` does in :func:`safety_task`, :func:`prime_workers`
    and :func:`safety_sweep`: its ``family`` is the file's stem (the runs go to
    ``runs/<stem>/<solver>/seed-<seed>``) and it flies its own UAVs, obstacles and seed.

    Attributes
    ----------
    path
        The TOML file.
    duration_s
        Mission length (s) flown; None: the file's ``scenario.duration_s``.
    overrides
        ``--set`` overrides applied to the file.
    """

    path: str
    duration_s: float | None = None
    overrides: tuple[str, ...] = ()

    @property
    def family(self) -> str:
        """The name of the course in the report: the file's stem."""
        return Path(self.path).stem

    @property
    def name(self) -> str:
        """The name of the course in the report (:attr:`family`, as for a
        :class:`SafetyCase`)."""
        return self.family

    def _load(self, duration: bool) -> Any:
        overrides = list(self.overrides)
        if duration and self.duration_s is not None:
            overrides.append(f"scenario.duration_s={float(self.duration_s)!r}")
        return load_scenario(Path(self.path), overrides)

    def scenario(self, seed: int | None = None) -> Any:
        """The loaded scenario (``duration_s`` applied); ``seed``, when given and not the
        file's, replaces ``scenario.seed``.

        Raises
        ------
        ConfigurationError
            Path ``--courses``: the file is missing or does not load (the loader's message,
            which names the file); path ``--duration``: the file loads but not for
            ``duration_s`` (its leader segments or formation schedule are shorter, or the
            length is not a multiple of its ``dt_s``).
        """
        try:
            s = self._load(duration=True)
        except (ConfigurationError, PluginError) as exc:
            if _user_override(exc):
                raise  # a bad --set: the loader's message names it
            try:
                self._load(duration=False)
            except (ConfigurationError, PluginError) as base:
                if _user_override(base):
                    raise
                text = " ".join(str(base).split())
                if getattr(base, "source", None) is None:
                    text = f"{self.path}: {text}"
                raise ConfigurationError(text, "--courses") from None
            reason = getattr(exc, "reason", None) or str(exc)
            where = getattr(exc, "path", None)
            detail = f"{where}: {reason}" if where and where != "scenario.duration_s" else reason
            raise ConfigurationError(
                f"{self.duration_s:g} s does not fit {self.path}: {' '.join(detail.split())}",
                "--duration",
            ) from None
        if seed is not None and int(seed) != s.seed:
            s = dataclasses.replace(s, seed=int(seed))
        return s


def _user_override(exc: Exception) -> bool:
    """Whether the loader blames one of the user's ``--set`` overrides (not the duration,
    which :class:`CourseFile` passes as an override itself)."""
    return getattr(exc, "source", None) == "--set" and exc.path != "scenario.duration_s"  # type: ignore[attr-defined]


def course_files(
    spec: str, duration_s: float | None = None, overrides: Sequence[str] = ()
) -> list[CourseFile]:
    """The courses of ``--courses``: comma-separated TOML files and directories (a directory
    gives its ``*.toml`` files, sorted by name, not recursing), in order, each file once,
    each flown with the ``--set`` ``overrides``.

    Raises
    ------
    ConfigurationError
        Path ``--courses``: nothing named, a path that does not exist, a directory without
        TOML files, or two files with the same stem (their runs would share a directory).
    """
    entries = [s.strip() for s in str(spec).split(",") if s.strip()]
    if not entries:
        raise ConfigurationError("must name at least one TOML file or directory", "--courses")
    files: list[Path] = []
    for entry in entries:
        path = Path(entry)
        if path.is_dir():
            found = sorted(p for p in path.glob("*.toml") if p.is_file())
            if not found:
                raise ConfigurationError(f"{entry}: no .toml files in this directory", "--courses")
            files += found
        elif path.is_file():
            files.append(path)
        else:
            raise ConfigurationError(f"{entry}: no such file or directory", "--courses")
    courses: list[CourseFile] = []
    seen: dict[Path, None] = {}
    stems: dict[str, Path] = {}
    for path in files:
        key = path.resolve()
        if key in seen:
            continue
        seen[key] = None
        if path.stem in stems:
            raise ConfigurationError(
                f"two courses named {path.stem!r} ({stems[path.stem]} and {path}): the runs "
                "and the report name a course by its file's stem; rename one",
                "--courses",
            )
        stems[path.stem] = path
        courses.append(CourseFile(str(path), duration_s, tuple(overrides)))
    return courses


def describe_courses(courses: Sequence[CourseFile]) -> dict[str, dict[str, Any]]:
    """``path``, ``n_uav``, ``duration_s`` (flown) and ``seed`` of each course, keyed by its
    name (``safety.json``'s ``courses``); every file is loaded here, so that one that does not
    load stops the sweep before anything flies (:meth:`CourseFile.scenario`)."""
    out: dict[str, dict[str, Any]] = {}
    for c in courses:
        s = c.scenario()
        out[c.family] = {
            "path": c.path,
            "n_uav": int(s.n_uav),
            "duration_s": float(s.duration),
            "seed": int(s.seed),
        }
    return out


def accepted_seeds(case: SafetyCase, n: int, first: int = 0) -> tuple[list[int], list[int]]:
    """The first ``n`` seeds (from ``first``) whose course the generator builds, and the seeds
    it refused on the way (excluded and listed in the report).

    Raises
    ------
    ConfigurationError
        Path ``--seeds``: more than ``MAX_REFUSED_SHARE * n + 20`` seeds refused.
    """
    kept: list[int] = []
    refused: list[int] = []
    seed = first
    while len(kept) < n:
        try:
            case.table(seed)
            kept.append(seed)
        except ConfigurationError:
            refused.append(seed)
            if len(refused) > MAX_REFUSED_SHARE * n + 20:
                raise ConfigurationError(
                    f"the {case.family} generator refused {len(refused)} of the first "
                    f"{seed + 1 - first} seeds from {first} (its obstacles cannot be placed); "
                    "fewer UAVs may help",
                    "--seeds",
                ) from None
        seed += 1
    return kept, refused


def _certificate_row(cert: Any) -> dict[str, Any]:
    """The sweep's figures of a :class:`~swarmpc.framework.analysis.verify.Certificate`."""
    checks = {c.name: c for c in cert.checks}

    def worst(name: str) -> float | str:
        value = checks[name].worst
        return "" if value is None else float(value)

    return {
        "certified": bool(cert.passed),
        "first_failed_check": cert.failed[0] if cert.failed else "",
        "collisions": int(checks["clearance_sampled"].detail.get("collisions", 0)),
        "separation_violations": int(checks["separation_sampled"].detail.get("violations", 0)),
        "zone_intrusions": int(checks["protection_zone"].detail.get("intrusions", 0)),
        "table5_violations": int(checks["table5"].detail["violations"]["total"]),
        "min_clearance_m": worst("clearance_sampled"),
        "min_clearance_continuous_m": worst("clearance_continuous"),
        "min_separation_m": worst("separation_sampled"),
    }


#: a loss of the formation still open when the flight ends is judged only when the flight went
#: on for at least this long (s) after the loss began, the obstacle field was behind the swarm
#: (no UAV detecting an obstacle) and the last formation change: a course that ends sooner
#: does not leave the time to regain it (10 s = 20 samples at the paper's rate)
REGAIN_WINDOW_S = 10.0


def _formation_row(summary: dict[str, Any], window_s: float = REGAIN_WINDOW_S) -> dict[str, Any]:
    """Formation losses of ``summary.json`` (``formation_gaps``, ``formed``, ``end_s``,
    ``last_detection_s``).

    A loss is regained when the formation is back within its phase (the time to regain is
    ``regained_at - lost_at``, s), or when it is still open at a scheduled formation change
    and the next phase's formation is formed (the UAVs leave their slots ahead of a change
    their horizon sees). A loss still open when the flight ends is not regained, unless the
    flight left less than ``window_s`` after the latest of the loss, the last obstacle
    detection and the start of the phase that followed it: then it is not judged (the
    schedule does not allow it). Verdict ``formation_verdict``: ``"regained"`` (every
    loss), ``"open"`` (a judged loss was not regained) or ``"unjudged"`` (only losses that
    were not judged).
    """
    gaps = summary.get("formation_gaps") or []
    phases = summary.get("formed") or []
    end = summary.get("end_s")
    seen = summary.get("last_detection_s")
    layer = summary.get("safety_layer") or {}
    times = []
    regained = unjudged = 0
    for g in gaps:
        if g["regained_at"] is not None:
            times.append(g["regained_at"] - g["lost_at"])
            regained += 1
            continue
        i = max((j for j, ph in enumerate(phases) if ph["t_start"] <= g["lost_at"]), default=-1)
        if 0 <= i < len(phases) - 1 and phases[i + 1]["formed_at"] is not None:
            regained += 1
            continue
        since = max(g["lost_at"], -math.inf if seen is None else seen)
        if 0 <= i < len(phases) - 1:
            since = max(since, phases[i + 1]["t_start"])
        if end is not None and end - since < window_s:
            unjudged += 1
    if regained + unjudged < len(gaps):
        verdict = "open"
    else:
        verdict = "unjudged" if unjudged else "regained"
    return {
        "formation_losses": len(gaps),
        "formation_regained": verdict == "regained",
        "formation_verdict": verdict,
        "regain_time_median_s": statistics.median(times) if times else "",
        "regain_times_s": times,
        "infeasible_steps": int(
            sum(v for k, v in (summary.get("status_counts") or {}).items() if k != "ok")
        ),
        "manoeuvres": int(layer.get("manoeuvres", 0)),
        "uncertified_steps": int(layer.get("uncertified", 0)),
        "steps": int(summary.get("steps", 0)),
    }


def safety_task(case: SafetyCase | CourseFile, seed: int, solver: str, out: str) -> dict[str, Any]:
    """One course flown by ``solver``, written to ``out/runs/<name>/<solver>/seed-<seed>``
    and certified with :func:`swarmpc.framework.analysis.verify.verify_result`; the row of the
    report, whose ``family`` is the case's name (a :class:`CourseFile`'s is its file's stem,
    its seed the file's).

    A run that raises is recorded (``error``, not certified, first failed check ``error``)
    so that one failure does not lose the sweep.
    """
    t0 = time.perf_counter()
    directory = Path(out) / "runs" / case.name / solver / f"seed-{seed}"
    row: dict[str, Any] = {
        "family": case.name,
        "seed": seed,
        "solver": solver,
        "directory": str(directory),
        "error": "",
    }
    try:
        run = simulate(case.scenario(seed), solver_name=solver)
        write_results(run, directory)
        cert = verify_result(directory)
        write_certificate(cert, directory / "certificate.json")
        summary = read_summary(directory) or {}
    except Exception as exc:  # recorded in the report; the other runs go on
        message = " ".join(f"{type(exc).__name__}: {exc}".split())
        row.update({c: "" for c in SAFETY_COLUMNS if c not in row})
        row.update(certified=False, first_failed_check="error", error=message, regain_times_s=[])
        row.update(formation_regained=False, formation_verdict="open")
    else:
        row.update(_certificate_row(cert))
        row.update(_formation_row(summary))
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def prime_workers(
    cases: Sequence[SafetyCase | CourseFile],
    seeds: dict[str, Sequence[int]],
    solvers: Sequence[str],
) -> None:
    """Fly the first step of one course per obstacle-kind table with every solver in this
    process, so that workers forked afterwards inherit the compiled kernels and solvers
    (:func:`swarmpc.validation.executors.inherits_parent_state`)."""

    def stop(_k: int, _res: Any) -> None:
        raise KeyboardInterrupt

    seen: set[tuple[str, ...]] = set()
    for case in cases:
        scenario = case.scenario(seeds[case.name][0])
        kinds = tuple(sorted({o.kind for o in scenario.obstacles}))
        if kinds in seen:
            continue
        seen.add(kinds)
        for name in solvers:
            simulate(scenario, solver_name=name, on_step=stop)


def safety_sweep(
    cases: Sequence[SafetyCase | CourseFile],
    seeds: dict[str, Sequence[int]],
    solvers: Sequence[str],
    out: str | Path,
    *,
    executor: Executor | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    journal: Journal | None = None,
) -> list[dict[str, Any]]:
    """Rows of :func:`safety_task` for every (case, seed, solver), in that order.

    ``seeds`` maps a case's name to its seeds. The runs are submitted seed-major (the first
    seed of every case and solver, then the second...), so that a sweep stopped early has
    flown every case about as often. ``on_done`` is called with each new row as it completes
    (in completion order; the progress of the CLI). ``journal``: the rows already in it are
    not flown again, and each new row is added to it as it lands (a sweep can be stopped and
    resumed, :class:`~swarmpc.validation.journal.Journal`).
    """
    ex = executor if executor is not None else SerialExecutor()
    order = [(c, int(s), name) for c in cases for s in seeds[c.name] for name in solvers]
    rank = {c.name: {int(s): i for i, s in enumerate(seeds[c.name])} for c in cases}
    todo = sorted(order, key=lambda t: rank[t[0].name][t[1]])  # stable: seed-major
    rows: dict[tuple[str, int, str], dict[str, Any]] = {}
    pending: set[Future] = set()

    def land(fut: Future) -> None:
        # in this thread: a task that raised (not a flight that failed, which is a row)
        # raises here, after the rows before it were journalled
        row = fut.result() if journal is None else journal.add(fut.result())
        rows[journal_key(row)] = row
        if on_done is not None:
            on_done(row)

    for case, seed, name in todo:
        key = (case.name, seed, name)
        if journal is not None and key in journal:
            rows[key] = journal.get(key)  # type: ignore[assignment]
            continue
        pending.add(ex.submit(safety_task, case, seed, name, str(out)))
        # what has landed is journalled before the next submission: with the serial
        # executor (which flies in ``submit``) every flight is kept as soon as it ends
        for fut in [f for f in pending if f.done()]:
            pending.discard(fut)
            land(fut)
    for fut in as_completed(pending):
        land(fut)
    return [rows[(c.name, s, name)] for c, s, name in order]


def journal_key(row: dict[str, Any]) -> tuple[str, int, str]:
    """The task of a safety-sweep row: (case name, seed, solver)."""
    return (str(row["family"]), int(row["seed"]), str(row["solver"]))


def _aggregate(rows: Sequence[dict[str, Any]], with_family: bool) -> dict[str, Any]:
    """The figures of one family and solver (or one solver over every family)."""

    def runs_with(key: str) -> int:
        return sum(1 for r in rows if r[key])

    def total(key: str) -> int:
        return int(sum(r[key] or 0 for r in rows))

    def smallest(key: str) -> float | None:
        values = [r[key] for r in rows if isinstance(r[key], float)]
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
        "runs_with_collision": runs_with("collisions"),
        "runs_with_separation_violation": runs_with("separation_violations"),
        "runs_with_zone_intrusion": runs_with("zone_intrusions"),
        "runs_with_table5_violation": runs_with("table5_violations"),
        "collisions": total("collisions"),
        "separation_violations": total("separation_violations"),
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
        "min_separation_m": smallest("min_separation_m"),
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


def _count_cell(entry: dict[str, Any], key: str, runs_key: str) -> str:
    return f"{entry[runs_key]} / {entry[key]}"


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
        "collisions (runs / samples)",
        "separation < 2 R^p (runs / samples)",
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
            _count_cell(e, "collisions", "runs_with_collision"),
            _count_cell(e, "separation_violations", "runs_with_separation_violation"),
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
        "samples in violation; formation regained = every loss of the formation (a UAV more "
        "than 1 m from its slot horizontally) ended within its phase or at a scheduled "
        "formation change followed by the next formation, over the runs where it can be "
        "judged (a loss still open at the end of a flight that went on for less than "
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
            f"- `{name}`: `{c['path']}` ({c['n_uav']} UAVs, {c['duration_s']:g} s, seed "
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


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m swarmpc.validation.sweeps safety [OPTIONS]``: ``swarmpc sweep safety
    --families field [OPTIONS]`` (the obstacle fields of the generator, 6 obstacles and
    30 s unless ``--obstacles`` / ``--duration`` say otherwise; ``--families`` or
    ``--courses`` among the options replaces ``--families field``); the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] != "safety":
        print(
            "usage: python -m swarmpc.validation.sweeps safety [swarmpc sweep safety options]",
            file=sys.stderr,
        )
        return 2
    given = {a.split("=", 1)[0] for a in args}
    if not given & {"--families", "--courses"}:
        args[1:1] = ["--families", "field"]
    return swarmpc_main(["sweep", *args])


if __name__ == "__main__":
    sys.exit(main())

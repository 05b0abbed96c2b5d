"""The safety sweep: seeded courses (or course files) flown and certified run by run.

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

Every run is an independent task on a :class:`concurrent.futures.Executor`; with
``journal`` every row is kept as it lands (:mod:`swarmpc.validation.journal`).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.results import read_summary, write_results
from swarmpc.framework.analysis.verify import verify_result, write_certificate
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError, PluginError
from swarmpc.framework.core.schema import check_count
from swarmpc.framework.io.courses import MAX_COURSE_UAVS, CourseParams, course_table
from swarmpc.framework.io.generator import MAX_OBSTACLES, GeneratorParams, generate_scenario
from swarmpc.framework.io.scenario import load_scenario, scenario_from_table
from swarmpc.validation.journal import Journal, run_tasks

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
    "collisions_along_steps",
    "separation_violations",
    "separation_violations_along_steps",
    "zone_intrusions",
    "table5_violations",
    "min_clearance_m",
    "min_clearance_continuous_m",
    "min_separation_m",
    "min_separation_continuous_m",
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
        # the strict counts: steps (the motion between two samples) through an obstacle, and
        # steps along which a pair comes closer than 2 R^p
        "collisions_along_steps": int(
            checks["clearance_continuous"].detail.get("penetrating_steps", 0)
        ),
        "separation_violations": int(checks["separation_sampled"].detail.get("violations", 0)),
        "separation_violations_along_steps": int(
            checks["separation_continuous"].detail.get("steps_below", 0)
        ),
        "zone_intrusions": int(checks["protection_zone"].detail.get("intrusions", 0)),
        "table5_violations": int(checks["table5"].detail["violations"]["total"]),
        "min_clearance_m": worst("clearance_sampled"),
        "min_clearance_continuous_m": worst("clearance_continuous"),
        "min_separation_m": worst("separation_sampled"),
        "min_separation_continuous_m": worst("separation_continuous"),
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
    order = [(c, int(s), name) for c in cases for s in seeds[c.name] for name in solvers]
    rank = {c.name: {int(s): i for i, s in enumerate(seeds[c.name])} for c in cases}
    todo = sorted(order, key=lambda t: rank[t[0].name][t[1]])  # stable: seed-major
    tasks = [((c.name, s, n), (c, s, n, str(out))) for c, s, n in todo]
    rows = run_tasks(tasks, safety_task, executor, journal=journal, on_done=on_done)
    return [rows[(c.name, s, name)] for c, s, name in order]


def journal_key(row: dict[str, Any]) -> tuple[str, int, str]:
    """The task of a safety-sweep row: (case name, seed, solver)."""
    return (str(row["family"]), int(row["seed"]), str(row["solver"]))

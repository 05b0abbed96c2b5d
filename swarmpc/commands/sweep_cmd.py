"""``swarmpc sweep safety``: seeded courses flown by each solver and certified.

``swarmpc sweep safety --families forest,walls,urban,movers --seeds N --solvers
apcmpio,ipopt --uavs 6 --workers 2 --out DIR [--duration S] [--scheduler ADDR]`` flies the
first N seeds of each family that the generator accepts (:mod:`swarmpc.framework.io.courses`;
``field``: the obstacle fields of :mod:`swarmpc.framework.io.generator`) with every solver in
closed loop, writes each run as a result directory under ``DIR/runs`` and certifies it with
:func:`swarmpc.framework.analysis.verify.verify_result`; ``DIR`` receives ``safety.json``,
``safety.csv`` and ``safety.md`` (:func:`swarmpc.validation.sweeps.write_safety_report`) and
the summary table is printed. The runs are tasks on the executor of
:func:`swarmpc.validation.executors.make_executor` (``--workers``, ``--scheduler``).
``--uavs 6,12`` flies every family with each swarm size (the report's rows and ``runs/``
are then named ``<family>-<n>uav``).

Every finished run is journalled in ``DIR/runs.jsonl`` as it lands
(:class:`swarmpc.validation.journal.Journal`); ``--resume`` keeps the runs already there and
flies only the missing ones (a long sweep can be stopped and resumed, or extended with more
seeds, families or solvers). The journal's header holds the hash of the package's code and
the options a run depends on; a journal written by other code or options is refused (exit 2).
Without ``--resume`` a new journal replaces the old one.

``swarmpc sweep safety --courses PATH[,PATH...] --solvers apcmpio,ipopt --workers 2 --out DIR
[--duration S]`` flies hand-written courses instead: each PATH is a scenario TOML file or a
directory of them (its ``*.toml``, sorted by name), each file flown with its own UAVs,
obstacles and ``[scenario] seed`` by every solver and certified the same way; the report's
rows are keyed by the file's stem (``family`` = the stem, runs in
``DIR/runs/<stem>/<solver>/seed-<seed>``). ``--families``, ``--seeds``, ``--first-seed``,
``--uavs`` and ``--obstacles`` do not apply to course files and are refused with it;
``--duration`` flies the first S seconds of every course; ``--set KEY=VALUE`` (repeatable,
as for ``swarmpc run``) changes every course, e.g. ``--set mpc.coordination=synchronous``.

Errors a user can cause (unknown family or solver, bad numbers, a course kind the loader does
not know, a course file that is missing or does not load) raise ``ConfigurationError`` /
``PluginError``: exit code 2 and one line, before anything is flown.
"""

from __future__ import annotations

import argparse
import hashlib
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from swarmpc.commands.validate_cmd import solver_names
from swarmpc.framework.core.compile_cache import package_hash
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_integer
from swarmpc.validation.executors import (
    SerialExecutor,
    check_workers,
    describe,
    inherits_parent_state,
    make_executor,
)
from swarmpc.validation.journal import Journal
from swarmpc.validation.sweeps import (
    SAFETY_FAMILIES,
    SafetyCase,
    accepted_seeds,
    course_files,
    describe_courses,
    journal_key,
    prime_workers,
    safety_sweep,
    safety_table,
    write_safety_report,
)

#: ``--families`` when neither it nor ``--courses`` is given
DEFAULT_FAMILIES = "forest,walls,urban,movers"
#: ``--seeds`` and ``--uavs`` when not given
DEFAULT_SEEDS = 10
DEFAULT_UAVS = 6
#: the journal of the finished runs in ``--out`` (``--resume`` reads it back)
JOURNAL_NAME = "runs.jsonl"
#: options of the seeded families that a sweep of course files refuses
_FAMILY_ONLY = (
    ("families", "--families"),
    ("seeds", "--seeds"),
    ("first_seed", "--first-seed"),
    ("uavs", "--uavs"),
    ("obstacles", "--obstacles"),
)


def _families(text: str) -> list[str]:
    """The ``--families`` list (order kept, duplicates dropped), checked against the
    families of the sweep."""
    names = list(dict.fromkeys(s.strip() for s in str(text).split(",") if s.strip()))
    allowed = ", ".join(SAFETY_FAMILIES)
    if not names:
        raise ConfigurationError(
            f"must name at least one family (allowed: {allowed})", "--families"
        )
    for name in names:
        if name not in SAFETY_FAMILIES:
            raise ConfigurationError(f"unknown family {name!r} (allowed: {allowed})", "--families")
    return names


def _seeds(value: Any) -> int:
    return check_integer(value, "--seeds", 1)


def _first_seed(value: Any) -> int:
    return check_integer(value, "--first-seed", 0)


def _uavs(value: Any) -> list[int]:
    """The ``--uavs`` list (``6`` or ``6,12``; order kept, duplicates dropped); each count is
    checked against the family by :meth:`~swarmpc.validation.sweeps.SafetyCase.check`."""
    if isinstance(value, int) and not isinstance(value, bool):
        return [value]
    counts: list[int] = []
    for part in str(value).split(","):
        try:
            counts.append(int(part.strip()))
        except ValueError:
            raise ConfigurationError(
                f"must be a UAV count or a comma-separated list of them (e.g. 6,12), got {value!r}",
                "--uavs",
            ) from None
    return list(dict.fromkeys(counts))


def _given(args: argparse.Namespace, name: str) -> Any:
    return getattr(args, name, None)


def command_line(args: argparse.Namespace, out: Path) -> str:
    """The canonical command line of ``args`` (quoted in ``safety.md``)."""
    parts = ["swarmpc", "sweep", "safety"]
    if _given(args, "courses") is not None:
        parts += ["--courses", args.courses, "--solvers", args.solvers]
    else:
        families = _given(args, "families")
        seeds = _given(args, "seeds")
        uavs = _given(args, "uavs")
        parts += ["--families", DEFAULT_FAMILIES if families is None else families]
        parts += ["--seeds", str(DEFAULT_SEEDS if seeds is None else seeds)]
        if _given(args, "first_seed"):
            parts += ["--first-seed", str(args.first_seed)]
        parts += ["--solvers", args.solvers, "--uavs", str(DEFAULT_UAVS if uavs is None else uavs)]
        if _given(args, "obstacles") is not None:
            parts += ["--obstacles", str(args.obstacles)]
    for item in _given(args, "set") or ():
        parts += ["--set", item]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    if args.scheduler is not None:
        parts += ["--scheduler", args.scheduler]
    return shlex.join([*parts, "--out", str(out)])


def _say(quiet: bool, t0: float, message: str) -> None:
    if not quiet:
        print(f"swarmpc sweep [{time.perf_counter() - t0:7.1f} s] {message}", file=sys.stderr)


def _verdict(row: dict[str, Any]) -> str:
    if row["error"]:
        return f"ERROR {row['error']}"
    if row["certified"]:
        return "certified"
    return f"NOT certified (first failing check: {row['first_failed_check']})"


def _print_table(doc: dict[str, Any]) -> None:
    header, rows = safety_table(doc)
    cells = [header[:10], *[[str(c) for c in r[:10]] for r in rows]]
    width = [max(len(r[j]) for r in cells) for j in range(10)]
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, width, strict=True)).rstrip())
    for r in rows:
        if r[-1] != "none":
            print(f"failing ({r[0]}, {r[1]}): {r[-1]}")


def _course_cases(args: argparse.Namespace) -> tuple[list[Any], dict[str, dict[str, Any]]]:
    """The :class:`~swarmpc.validation.sweeps.CourseFile` of ``--courses`` and what each
    holds (:func:`~swarmpc.validation.sweeps.describe_courses`), every file loaded
    (ConfigurationError naming ``--courses`` otherwise)."""
    if _given(args, "families") is not None:
        raise ConfigurationError(
            "cannot be combined with --families: the course files are flown instead of the "
            "generated families; give one or the other",
            "--courses",
        )
    for name, option in _FAMILY_ONLY:
        if _given(args, name) is not None:
            raise ConfigurationError(
                f"{option} does not apply to course files (each flies its own UAVs, obstacles "
                "and seed); leave it out",
                "--courses",
            )
    courses = course_files(args.courses, args.duration, tuple(_given(args, "set") or ()))
    return courses, describe_courses(courses)


def _family_cases(args: argparse.Namespace) -> tuple[list[Any], dict[str, int]]:
    """The :class:`~swarmpc.validation.sweeps.SafetyCase` of ``--families`` (checked) and
    the seed options (``n_seeds``, ``first_seed``, ``n_uav``)."""
    families_text = _given(args, "families")
    families = _families(DEFAULT_FAMILIES if families_text is None else families_text)
    seeds_given = _given(args, "seeds")
    n_seeds = _seeds(DEFAULT_SEEDS if seeds_given is None else seeds_given)
    first_given = _given(args, "first_seed")
    first_seed = _first_seed(0 if first_given is None else first_given)
    uavs = _given(args, "uavs")
    counts = _uavs(DEFAULT_UAVS if uavs is None else uavs)
    obstacles = _given(args, "obstacles")
    if obstacles is not None and "field" not in families:
        raise ConfigurationError("applies to the family 'field' only", "--obstacles")
    overrides = tuple(_given(args, "set") or ())
    n_obs = 6 if obstacles is None else obstacles
    cases = [
        SafetyCase(f, n, args.duration, n_obs, overrides, f"{f}-{n}uav" if len(counts) > 1 else "")
        for f in families
        for n in counts
    ]
    for case in cases:
        case.check()
    n_uav: int | list[int] = counts[0] if len(counts) == 1 else counts
    return cases, {"n_seeds": n_seeds, "first_seed": first_seed, "n_uav": n_uav}


def journal_header(
    args: argparse.Namespace, cases: list[Any], n_uav: int | list[int] | None
) -> dict[str, Any]:
    """What every row of a sweep depends on besides its (course, seed, solver): the code
    (:func:`~swarmpc.framework.core.compile_cache.package_hash`), the swarm sizes, the
    duration, the obstacles of a field, the ``--set`` overrides and, for course files, each
    file's content. A journal with another header is refused by ``--resume``."""
    header: dict[str, Any] = {
        "code": package_hash(),
        "uavs": n_uav,
        "duration_s": args.duration,
        "obstacles": _given(args, "obstacles"),
        "set": list(_given(args, "set") or ()),
    }
    if _given(args, "courses") is not None:
        header["courses"] = {
            c.name: hashlib.sha256(Path(c.path).read_bytes()).hexdigest() for c in cases
        }
    return header


def cmd_sweep(args: argparse.Namespace) -> int:
    """``swarmpc sweep safety``: fly, certify and report (module docstring); exit code 0.

    Parameters
    ----------
    args
        ``sweep_command`` (``"safety"``), ``families``, ``courses``, ``seeds``,
        ``first_seed``, ``solvers``, ``uavs``, ``obstacles``, ``duration``, ``workers``,
        ``scheduler``, ``out``, ``resume``, ``quiet`` (None: the option was not given).
    """
    if getattr(args, "sweep_command", None) != "safety":
        raise ConfigurationError(
            f"unknown sweep {getattr(args, 'sweep_command', None)!r} (allowed: safety)", "sweep"
        )
    with_courses = _given(args, "courses") is not None
    if with_courses:
        cases, courses = _course_cases(args)
    else:
        cases, opts = _family_cases(args)
    names = solver_names(args.solvers)
    check_workers(args.workers)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"cannot create {out}: {exc.strerror or exc}", "--out") from None
    t0 = time.perf_counter()
    seeds: dict[str, list[int]] = {}
    excluded: dict[str, list[int]] = {}
    if with_courses:
        seeds = {name: [c["seed"]] for name, c in courses.items()}
        excluded = {name: [] for name in courses}
        what = f"{len(cases)} course files"
    else:
        for case in cases:
            seeds[case.name], excluded[case.name] = accepted_seeds(
                case, opts["n_seeds"], opts["first_seed"]
            )
            case.scenario(seeds[case.name][0])  # a kind the loader does not know: exit 2 now
        what = f"{', '.join(c.name for c in cases)} x {opts['n_seeds']} seeds"
    total = sum(len(v) for v in seeds.values()) * len(names)
    where = describe(args.workers, args.scheduler)
    resume = bool(_given(args, "resume"))
    header = journal_header(args, cases, None if with_courses else opts["n_uav"])
    journal = Journal(out / JOURNAL_NAME, journal_key, header, resume=resume)
    tasks = [(c.name, s, n) for c in cases for s in seeds[c.name] for n in names]
    reused = sum(1 for t in tasks if t in journal)
    _say(args.quiet, t0, f"{total} runs: {what} x {', '.join(names)} ({where})")
    if resume:
        _say(args.quiet, t0, f"{reused} of them already in {journal.path}: not flown again")
    done = [reused]

    def tick(row: dict[str, Any]) -> None:
        done[0] += 1
        _say(
            args.quiet,
            t0,
            f"{done[0]}/{total} {row['family']} seed {row['seed']} {row['solver']}: "
            f"{_verdict(row)} ({row['wall_time_s']:.0f} s)",
        )

    with make_executor(args.workers, args.scheduler) as ex:
        if reused < total and inherits_parent_state(ex) and not isinstance(ex, SerialExecutor):
            _say(args.quiet, t0, "compiling the kernels and solvers once before the workers fork")
            prime_workers(cases, seeds, names)
        rows = safety_sweep(cases, seeds, names, out, executor=ex, on_done=tick, journal=journal)
    if with_courses:
        meta: dict[str, Any] = {"courses": courses, "duration_s": args.duration}
    else:
        meta = {
            "n_uav": opts["n_uav"],
            "duration_s": args.duration,
            "seeds_per_family": opts["n_seeds"],
        }
    meta.update(executor=where, wall_time_s=time.perf_counter() - t0)
    meta.update(runs_resumed=reused, code=header["code"])
    doc = write_safety_report(rows, out, command_line(args, out), excluded, meta)
    _print_table(doc)
    print(f"safety report: {out / 'safety.md'} ({meta['wall_time_s']:.0f} s)")
    return 0

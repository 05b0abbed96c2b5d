"""``swarmpc sweep safety``: seeded courses flown by each solver and certified.

``swarmpc sweep safety --families forest,walls,urban,movers --seeds N --solvers
apcmpio,ipopt --uavs 6 --workers 2 --out DIR [--duration S] [--scheduler ADDR]`` flies the
first N seeds of each family that the generator accepts (:mod:`swarmpc.framework.courses`;
``field``: the obstacle fields of :mod:`swarmpc.framework.generator`) with every solver in
closed loop, writes each run as a result directory under ``DIR/runs`` and certifies it with
:func:`swarmpc.framework.verify.verify_result`; ``DIR`` receives ``safety.json``,
``safety.csv`` and ``safety.md`` (:func:`swarmpc.validation.sweeps.write_safety_report`) and
the summary table is printed. The runs are tasks on the executor of
:func:`swarmpc.validation.executors.make_executor` (``--workers``, ``--scheduler``).

Errors a user can cause (unknown family or solver, bad numbers, a course kind the loader does
not know) raise ``ConfigurationError`` / ``PluginError``: exit code 2 and one line.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from swarmpc.framework.errors import ConfigurationError


def _families(text: str) -> list[str]:
    """The ``--families`` list (order kept, duplicates dropped), checked against the
    families of the sweep."""
    from swarmpc.validation.sweeps import SAFETY_FAMILIES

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
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigurationError(f"must be an integer >= 1, got {value!r}", "--seeds")
    return value


def command_line(args: argparse.Namespace, out: Path) -> str:
    """The canonical command line of ``args`` (quoted in ``safety.md``)."""
    parts = ["swarmpc", "sweep", "safety", "--families", args.families]
    parts += ["--seeds", str(args.seeds), "--solvers", args.solvers, "--uavs", str(args.uavs)]
    if args.obstacles is not None:
        parts += ["--obstacles", str(args.obstacles)]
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
    from swarmpc.validation.sweeps import safety_table

    header, rows = safety_table(doc)
    cells = [header[:10], *[[str(c) for c in r[:10]] for r in rows]]
    width = [max(len(r[j]) for r in cells) for j in range(10)]
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, width, strict=True)).rstrip())
    for r in rows:
        if r[-1] != "none":
            print(f"failing ({r[0]}, {r[1]}): {r[-1]}")


def cmd_sweep(args: argparse.Namespace) -> int:
    """``swarmpc sweep safety``: fly, certify and report (module docstring); exit code 0.

    Parameters
    ----------
    args
        ``sweep_command`` (``"safety"``), ``families``, ``seeds``, ``solvers``, ``uavs``,
        ``obstacles``, ``duration``, ``workers``, ``scheduler``, ``out``, ``quiet``.
    """
    from swarmpc.commands.validate_cmd import solver_names
    from swarmpc.validation.executors import (
        SerialExecutor,
        check_workers,
        describe,
        inherits_parent_state,
        make_executor,
    )
    from swarmpc.validation.sweeps import (
        SafetyCase,
        accepted_seeds,
        prime_workers,
        safety_sweep,
        write_safety_report,
    )

    if getattr(args, "sweep_command", None) != "safety":
        raise ConfigurationError(
            f"unknown sweep {getattr(args, 'sweep_command', None)!r} (allowed: safety)", "sweep"
        )
    families = _families(args.families)
    n_seeds = _seeds(args.seeds)
    names = solver_names(args.solvers)
    check_workers(args.workers)
    if args.obstacles is not None and "field" not in families:
        raise ConfigurationError("applies to the family 'field' only", "--obstacles")
    cases = [
        SafetyCase(f, args.uavs, args.duration, 6 if args.obstacles is None else args.obstacles)
        for f in families
    ]
    for case in cases:
        case.check()
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"cannot create {out}: {exc.strerror or exc}", "--out") from None
    t0 = time.perf_counter()
    seeds: dict[str, list[int]] = {}
    excluded: dict[str, list[int]] = {}
    for case in cases:
        seeds[case.family], excluded[case.family] = accepted_seeds(case, n_seeds)
        case.scenario(seeds[case.family][0])  # a kind the loader does not know: exit 2 now
    total = sum(len(v) for v in seeds.values()) * len(names)
    where = describe(args.workers, args.scheduler)
    _say(
        args.quiet,
        t0,
        f"{total} runs: {', '.join(families)} x {n_seeds} seeds x {', '.join(names)} ({where})",
    )
    done = [0]

    def tick(row: dict[str, Any]) -> None:
        done[0] += 1
        _say(
            args.quiet,
            t0,
            f"{done[0]}/{total} {row['family']} seed {row['seed']} {row['solver']}: "
            f"{_verdict(row)} ({row['wall_time_s']:.0f} s)",
        )

    with make_executor(args.workers, args.scheduler) as ex:
        if inherits_parent_state(ex) and not isinstance(ex, SerialExecutor):
            _say(args.quiet, t0, "compiling the kernels and solvers once before the workers fork")
            prime_workers(cases, seeds, names)
        rows = safety_sweep(cases, seeds, names, out, executor=ex, on_done=tick)
    meta = {
        "n_uav": args.uavs,
        "duration_s": args.duration,
        "seeds_per_family": n_seeds,
        "executor": where,
        "wall_time_s": time.perf_counter() - t0,
    }
    doc = write_safety_report(rows, out, command_line(args, out), excluded, meta)
    _print_table(doc)
    print(f"safety report: {out / 'safety.md'} ({meta['wall_time_s']:.0f} s)")
    return 0

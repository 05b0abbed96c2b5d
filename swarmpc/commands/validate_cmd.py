"""``swarmpc validate``: the same-instance and closed-loop solver comparisons.

1. Record the MPC instances of the scenario's closed loop driven by ``apcmpio`` (every
   ``--every``-th step), and re-solve each with every solver of ``--solvers`` and the
   multi-start IPOPT reference (:mod:`swarmpc.validation.same_instance`).
2. Drive the closed loop with every solver and seeds 0 .. ``--seeds`` - 1
   (:mod:`swarmpc.validation.closed_loop`).
3. Write the report directory (:mod:`swarmpc.validation.report`) and print a short table.

The tasks run on the executor of :func:`swarmpc.validation.executors.make_executor`
(``--workers``, ``--scheduler``). Errors a user can cause raise
:class:`~swarmpc.framework.core.errors.ConfigurationError` / ``PluginError`` (exit 2, one line).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from swarmpc.framework.core.compile_cache import package_hash
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.validation.campaign import check_solvers, positive_int, report_dir, validate
from swarmpc.validation.executors import check_workers, describe, make_executor
from swarmpc.validation.fault_flights import fault_key
from swarmpc.validation.journal import Journal
from swarmpc.validation.sweeps import fault_sweep, write_fault_report


class _Progress:
    """Progress lines on stderr (nothing with ``--quiet``)."""

    def __init__(self, quiet: bool, command: str = "validate") -> None:
        self.quiet = quiet
        self.command = command
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if not self.quiet:
            el = time.perf_counter() - self.t0
            print(f"swarmpc {self.command} [{el:7.1f} s] {message}", file=sys.stderr, flush=True)


def solver_names(text: str) -> list[str]:
    """The ``--solvers`` list, checked against the solver registry (order kept, duplicates
    dropped; :func:`swarmpc.validation.campaign.check_solvers`).

    Raises
    ------
    ConfigurationError
        Empty list.
    PluginError
        An unknown or broken solver (the message lists the known solvers).
    """
    return check_solvers(str(text).split(","), "--solvers")


def command_line(args: Any, out: Path) -> str:
    """The canonical command line of ``args`` (quoted in report.md)."""
    parts = ["swarmpc", "validate"]
    if args.scenario:
        parts.append(str(args.scenario))
    if args.faults:
        parts += ["--faults", "--losses", args.losses, "--delays", args.delays]
        if getattr(args, "noises", None) is not None:
            parts += ["--noises", args.noises]
    else:
        parts += ["--solvers", args.solvers, "--seeds", str(args.seeds)]
        parts += ["--every", str(args.every)]
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    if args.scheduler is not None:
        parts += ["--scheduler", args.scheduler]
    for s in args.set:
        parts += ["--set", s]
    parts += [
        f
        for f, on in (
            ("--skip-closed-loop", args.skip_closed_loop),
            ("--skip-instances", args.skip_instances),
        )
        if on
    ]
    parts += ["--out", str(out)]
    return shlex.join(parts)


def _out_dir(args: Any, scenario_name: str) -> Path:
    return report_dir(Path(args.out) if args.out else Path("validation") / scenario_name, "--out")


def _print_tables(doc: dict[str, Any], names: Sequence[str], path: Path) -> None:
    print(f"validation report: {path / 'report.md'}")
    if doc.get("instances"):
        print(f"same instances ({doc['instances']}): gap in %, time in ms")
        print(
            f"  {'solver':<16}{'median':>10}{'p95':>10}{'max':>10}{'infeas.':>9}"
            f"{'hard viol.':>11}{'time med.':>11}"
        )
        for n in [*names, "reference"]:
            e = doc.get(n)
            if e is None:
                continue
            print(
                f"  {n:<16}{100 * e['gap_median']:>10.3g}{100 * e['gap_p95']:>10.3g}"
                f"{100 * e['gap_max']:>10.3g}{e['infeasible_instances']:>9d}"
                f"{e['hard_violations']:>11d}{e['time_median_ms']:>11.3g}"
            )
    closed = doc["closed_loop"]["solvers"]
    if closed:
        print(f"closed loop (seeds {len(doc['closed_loop']['seeds'])}): mean ± std")
        print(
            f"  {'solver':<16}{'total objective':>24}{'solve ms':>10}{'form. err. m':>14}"
            f"{'min sep. m':>12}{'min clear. m':>14}"
        )
        for n, c in closed.items():
            tot = c["total_objective"]
            print(
                f"  {n:<16}{tot['mean']:>14.6g} ± {tot['std']:<7.3g}"
                f"{c['solve_time_mean_ms']['mean']:>10.3g}"
                f"{c['formation_error_xy_mean_m']['mean']:>14.3g}"
                f"{c['min_separation_m']['min']:>12.3g}{c['min_clearance_m']['min']:>14.3g}"
            )


def _numbers(text: str, option: str, kind: type) -> list:
    """Comma-separated numbers of ``option`` (ConfigurationError naming it)."""
    try:
        values = [kind(v) for v in str(text).split(",") if v.strip()]
    except ValueError:
        raise ConfigurationError(
            f"must be comma-separated {kind.__name__} values, got {text!r}", option
        ) from None
    if not values:
        raise ConfigurationError("needs at least one value", option)
    return values


#: the journal of the finished cells in the fault sweep's --out (``--resume`` reads it back)
FAULT_JOURNAL = "faults.jsonl"


def _file_sha(scenario: str | None) -> str | None:
    """SHA-256 of a scenario file's content (None for a shipped name or the default)."""
    path = Path(scenario) if scenario else None
    return hashlib.sha256(path.read_bytes()).hexdigest() if path and path.is_file() else None


def _cell_line(r: dict[str, Any]) -> str:
    """One fault-sweep cell on one line (the progress and the closing table)."""
    return (
        f"noise {r['position_noise_m']:g} loss {r['packet_loss']:.1f} delay "
        f"{r['delay_steps']}: min separation {r['min_separation_m']:.2f} m (along steps "
        f"{r['min_separation_along_steps_m']:.2f} m), collisions {r['collisions']}, zone "
        f"growth {r.get('zone_growth_samples', 'not counted')}, Table 5 "
        f"violations {r['table5_violations']}, formation error "
        f"{r['formation_error_mean_m']:.2f} m"
    )


def _fault_sweep(args: Any) -> int:
    """``--faults``: the communication-fault sweep (swarmpc.validation.sweeps) over
    ``--noises`` x ``--losses`` x ``--delays``."""
    check_workers(args.workers)
    sc = load_scenario(args.scenario, args.set)
    out = _out_dir(args, sc.name)
    say = _Progress(args.quiet)
    losses = _numbers(args.losses, "--losses", float)
    delays = _numbers(args.delays, "--delays", int)
    # --noises: position-noise standard deviations (m); default the scenario's
    noises_text = getattr(args, "noises", None)
    noises = (
        _numbers(noises_text, "--noises", float)
        if noises_text is not None
        else [sc.faults.position_noise_m]
    )
    if any(not 0.0 <= p <= 1.0 for p in losses):
        raise ConfigurationError(f"must be in [0, 1], got {args.losses}", "--losses")
    if any(d < 0 for d in delays):
        raise ConfigurationError(f"must be >= 0, got {args.delays}", "--delays")
    if any(not (math.isfinite(s) and s >= 0) for s in noises):
        raise ConfigurationError(f"must be finite and >= 0 (m), got {noises_text}", "--noises")
    for d in delays:
        if d >= sc.faults.max_plan_age_steps:
            raise ConfigurationError(
                f"must be below faults.max_plan_age_steps ({sc.faults.max_plan_age_steps}), "
                f"got {d}",
                "--delays",
            )
    for s in noises:  # a noise bound that leaves no admissible vertical rate: refuse early
        f = dataclasses.replace(sc.faults, position_noise_m=s, delay_steps=0)
        try:
            f.controller_view(sc.model, sc.mpc, sc.dt)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{s:g} m: {exc.reason}", "--noises") from None
    say(
        f"fault sweep on {sc.name}: position noise {noises} m x packet loss {losses} x delay "
        f"{delays} steps"
    )
    # every cell is journalled as it lands; --resume flies only the missing cells of the
    # same campaign (same code, scenario, overrides and fault seed)
    header = {
        "code": package_hash(),
        "scenario": args.scenario or "paper",
        "scenario_sha256": _file_sha(args.scenario),
        "set": list(args.set or ()),
        "seed": sc.faults.seed,
    }
    journal = Journal(
        out / FAULT_JOURNAL, fault_key, header, resume=bool(getattr(args, "resume", False))
    )
    total = len(noises) * len(losses) * len(delays)
    done = [sum(1 for s in noises for p in losses for d in delays if (s, p, d) in journal)]
    if done[0]:
        say(f"{done[0]} of {total} cells already in {journal.path}: not flown again")

    def tick(r: dict[str, Any]) -> None:
        done[0] += 1
        say(f"{done[0]}/{total} {_cell_line(r)}")

    with make_executor(args.workers, args.scheduler) as ex:
        rows = fault_sweep(
            sc,
            losses=losses,
            delays=delays,
            noises=noises,
            executor=ex,
            seed=sc.faults.seed,
            on_done=tick,
            journal=journal,
        )
    path = write_fault_report(
        rows, out, command_line(args, out), sc.mpc.protection_radius, scenario=sc
    )
    for r in rows:
        print(_cell_line(r))
    print(path)
    return 0


def cmd_validate(args: Any) -> int:
    """Parse the options, run :func:`swarmpc.validation.campaign.validate` and print a short
    table; exit code 0."""
    if args.faults:
        return _fault_sweep(args)
    if getattr(args, "resume", False):
        raise ConfigurationError("only with --faults (the fault sweep's journal)", "--resume")
    n_seeds = positive_int(args.seeds, "--seeds")
    every = positive_int(args.every, "--every")
    check_workers(args.workers)
    if args.skip_closed_loop and args.skip_instances:
        raise ConfigurationError(
            "with --skip-closed-loop there is nothing left to do", "--skip-instances"
        )
    names = solver_names(args.solvers)
    sc = load_scenario(args.scenario, args.set)
    out = _out_dir(args, sc.name)
    with make_executor(args.workers, args.scheduler) as ex:
        doc = validate(
            sc,
            solvers=names,
            out=out,
            seeds=n_seeds,
            every=every,
            instances=not args.skip_instances,
            closed_loop=not args.skip_closed_loop,
            executor=ex,
            executor_description=describe(args.workers, args.scheduler),
            command=command_line(args, out),
            progress=_Progress(args.quiet),
        )
    _print_tables(doc, names, out)
    return 0

"""The validation campaign as a library call: what ``swarmpc validate`` does, for scripts.

:func:`validate` records the MPC instances of a scenario's closed loop (driven by APCMPIO,
every ``every``-th step), re-solves each with every named solver and the multi-start IPOPT
reference (:mod:`swarmpc.validation.same_instance`), drives the closed loop with every solver
and seed (:mod:`swarmpc.validation.closed_loop`), and writes the report directory
(:mod:`swarmpc.validation.report`). The CLI parses its options and calls it; a validation
script calls it directly::

    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.validation import validate

    doc = validate(load_scenario("paper"), solvers=["apcmpio", "ipopt"], seeds=2, every=8,
                   out="my_validation")
    doc["apcmpio"]["gap_median"]          # same-instance gap (fraction of the free part)

The tasks run on ``executor`` (:func:`swarmpc.validation.executors.make_executor`; None: in
this process). The results do not depend on the executor: every task is seeded by its
instance index or its seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import ConfigurationError, PluginError
from swarmpc.framework.core.schema import check_integer
from swarmpc.validation.closed_loop import run_closed_loop, summarise_run
from swarmpc.validation.executors import SerialExecutor, inherits_parent_state
from swarmpc.validation.instances import record_instances
from swarmpc.validation.report import write_report
from swarmpc.validation.same_instance import compare

#: number of progress reports of the same-instance part
PROGRESS_CHUNKS = 10

Progress = Callable[[str], None]


def check_solvers(names: Iterable[str], option: str = "solvers") -> list[str]:
    """Solver names checked against the registry (order kept, duplicates dropped).

    Raises
    ------
    ConfigurationError
        Empty list (``option`` names the field).
    PluginError
        An unknown or broken solver (the message lists the known solvers).
    """
    out = list(dict.fromkeys(str(s).strip() for s in names if str(s).strip()))
    if not out:
        raise ConfigurationError(
            f"must name at least one solver; known: {', '.join(registry.solvers.names())}", option
        )
    for name in out:
        try:
            registry.solvers.get(name)
        except PluginError as exc:
            raise PluginError(f"{option}: {exc}") from None
    return out


def positive_int(value: Any, option: str) -> int:
    """``value`` if it is an integer >= 1, else a ConfigurationError naming ``option``."""
    return check_integer(value, option, 1)


def report_dir(out: str | Path, option: str = "out") -> Path:
    """The report directory ``out``, created (a ConfigurationError naming ``option`` when it
    cannot be)."""
    path = Path(out)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"cannot create {path}: {exc.strerror or exc}", option) from None
    return path


def same_instances(
    instances: Sequence[Any],
    solvers: Sequence[str],
    executor: Any = None,
    *,
    prime: bool = False,
    progress: Progress | None = None,
    options: Mapping[str, Mapping[str, Any]] | None = None,
) -> list[dict[str, Any]]:
    """:func:`~swarmpc.validation.same_instance.compare` of recorded instances, in chunks
    (for progress; the rows do not depend on the chunking).

    ``prime``: solve the first instance in this process before the pool starts, so that
    forked workers inherit every solver's compiled kernels. ``options``: per solver name
    (:func:`~swarmpc.validation.same_instance.solve_instance`).
    """
    rows: list[dict[str, Any]] = []
    start = 0
    if prime and instances:
        rows += compare(instances[:1], solvers, options=options)
        start = 1
    size = max(1, math.ceil(len(instances) / PROGRESS_CHUNKS))
    for i in range(start, len(instances), size):
        rows += compare(
            instances[i : i + size], solvers, executor=executor, chunksize=1, options=options
        )
        if progress is not None:
            n = min(i + size, len(instances))
            progress(f"same instances: {n}/{len(instances)} re-solved")
    return rows


def validate(
    scenario: Any,
    *,
    solvers: Sequence[str],
    out: str | Path,
    seeds: int = 1,
    every: int = 1,
    instances: bool = True,
    closed_loop: bool = True,
    executor: Any = None,
    executor_description: str | None = None,
    command: str = "",
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Run the validation campaign of ``scenario`` and write its report directory.

    Parameters
    ----------
    scenario
        A loaded scenario (:func:`swarmpc.framework.io.scenario.load_scenario`).
    solvers
        Registered solver names (:func:`check_solvers`).
    out
        Report directory (created): ``report.md``, ``validation.json``, ``instances.csv``,
        ``closed_loop.csv`` and the figures (:func:`swarmpc.validation.report.write_report`).
    seeds
        Closed-loop seeds 0 .. ``seeds`` - 1 per solver (>= 1).
    every
        Record every ``every``-th step's instances (>= 1).
    instances, closed_loop
        Which parts to run (at least one).
    executor
        Where the tasks run (:func:`swarmpc.validation.executors.make_executor`); None: in
        this process.
    executor_description
        How ``executor`` is described in the report (default: derived from it).
    command
        The command line quoted in ``report.md`` (empty for a script).
    progress
        Called with a line of text at each stage (None: silent).

    Returns
    -------
    dict
        The document written to ``validation.json``: per solver the same-instance figures
        (``gap_median``, ``gap_p95``, ``n_gaps``, ...) and ``closed_loop`` (per solver the
        mean / std / min / max of each closed-loop metric).

    Raises
    ------
    ConfigurationError
        A bad ``seeds`` / ``every``, nothing to do, or an ``out`` that cannot be created.
    PluginError
        An unknown solver.
    """
    n_seeds = positive_int(seeds, "seeds")
    every = positive_int(every, "every")
    if not (instances or closed_loop):
        raise ConfigurationError("nothing to do: both parts are off", "instances")
    names = check_solvers(solvers)
    out = report_dir(out)
    ex = executor if executor is not None else SerialExecutor()
    where = executor_description or ("in this process" if executor is None else str(ex))
    say = progress or (lambda _message: None)
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    runs: list[Any] = []
    known: dict[tuple[str, int], Any] = {}
    if instances:
        say(
            f"recording the MPC instances of {scenario.name} ({scenario.n_steps} steps, "
            f"apcmpio, steps k = 0, {every}, {2 * every}, ...)"
        )
        insts, rec = record_instances(scenario, solver_name="apcmpio", every=every)
        if "apcmpio" in names and 0 <= rec.seed < n_seeds:
            known[("apcmpio", rec.seed)] = summarise_run(rec)  # the same run, not redone
        say(
            f"{len(insts)} instances; re-solving with {', '.join(names)} and the "
            f"multi-start IPOPT reference ({where})"
        )
        # the scenario's [solver.options] go to its own solver, as in the closed loop
        opts = {scenario.solver_name: scenario.solver_options}
        rows = same_instances(
            insts, names, ex, prime=inherits_parent_state(ex), progress=say, options=opts
        )
    if closed_loop:
        total = len(names) * n_seeds
        done = [len(known)]

        def tick(run: Any) -> None:
            done[0] += 1
            say(
                f"closed loop {done[0]}/{total}: {run.solver} seed {run.seed}, total "
                f"objective {run.metrics['total_objective']:.6g}"
            )

        say(f"closed loops: {len(names)} solver(s) x {n_seeds} seed(s) ({where})")
        runs = run_closed_loop(
            scenario, names, range(n_seeds), executor=ex, known=known, on_done=tick
        )
    meta = {
        "every": every,
        "executor": where,
        "wall_time_s": time.perf_counter() - t0,
        "solvers": names,
    }
    return write_report(
        out,
        scenario_name=scenario.name,
        rows=rows,
        runs=runs,
        seeds=list(range(n_seeds)),
        command=command,
        meta=meta,
    )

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

Every run is an independent task on a :class:`concurrent.futures.Executor`. The fault sweep
is :mod:`swarmpc.validation.fault_flights`, the safety sweep
:mod:`swarmpc.validation.safety_flights` (its report :mod:`swarmpc.validation.safety_report`);
this module gathers their public names and is the ``python -m`` entry of the safety sweep.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from swarmpc.cli import main as swarmpc_main
from swarmpc.validation.fault_flights import (
    DELAYS,
    FAULT_COLUMNS,
    LOSSES,
    NOISES,
    fault_sweep,
    fault_task,
    write_fault_report,
)
from swarmpc.validation.safety_flights import (
    FIELD_DURATION_S,
    MAX_REFUSED_SHARE,
    REGAIN_WINDOW_S,
    SAFETY_COLUMNS,
    SAFETY_FAMILIES,
    CourseFile,
    SafetyCase,
    accepted_seeds,
    course_files,
    describe_courses,
    journal_key,
    prime_workers,
    safety_sweep,
    safety_task,
)
from swarmpc.validation.safety_report import (
    safety_table,
    summarise_safety,
    write_safety_report,
)

__all__ = [
    "DELAYS",
    "FAULT_COLUMNS",
    "FIELD_DURATION_S",
    "LOSSES",
    "MAX_REFUSED_SHARE",
    "NOISES",
    "REGAIN_WINDOW_S",
    "SAFETY_COLUMNS",
    "SAFETY_FAMILIES",
    "CourseFile",
    "SafetyCase",
    "accepted_seeds",
    "course_files",
    "describe_courses",
    "fault_sweep",
    "fault_task",
    "journal_key",
    "prime_workers",
    "safety_sweep",
    "safety_table",
    "safety_task",
    "summarise_safety",
    "write_fault_report",
    "write_safety_report",
]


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

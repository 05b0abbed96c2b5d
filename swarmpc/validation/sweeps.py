"""Safety sweeps: communication faults, and seeded courses certified run by run.

The fault sweep (``swarmpc validate --faults``) is :mod:`swarmpc.validation.fault_flights`;
the safety sweep (``swarmpc sweep safety``, ``python -m swarmpc.validation.sweeps safety``) is
:mod:`swarmpc.validation.safety_flights`, its report :mod:`swarmpc.validation.safety_report`.
This module gathers their public names and is the ``python -m`` entry of the safety sweep.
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

"""``swarmpc reproduce``: the paper's section 5 claims, measured
(:mod:`swarmpc.validation.reproduce`)."""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any

from swarmpc.commands.validate_cmd import _Progress
from swarmpc.framework.io.scenario import load_scenario
from swarmpc.validation.executors import check_workers, describe, make_executor
from swarmpc.validation.reproduce import reproduce, verdict


def command_line(args: Any) -> str:
    """The canonical command line of ``args`` (quoted in report.md)."""
    parts = ["swarmpc", "reproduce"]
    if args.scenario:
        parts.append(str(args.scenario))
    parts += ["--seeds", str(args.seeds), "--every", str(args.every)]
    if args.workers is not None:
        parts += ["--workers", str(args.workers)]
    for s in args.set:
        parts += ["--set", s]
    parts += ["--out", str(args.out)]
    return shlex.join(parts)


def cmd_reproduce(args: Any) -> int:
    """Fly, compare and write ``DIR/report.md`` and ``DIR/reproduce.json``; print the table."""
    check_workers(args.workers)
    sc = load_scenario(args.scenario, args.set)
    with make_executor(args.workers, None) as ex:
        doc = reproduce(
            sc,
            out=Path(args.out),
            seeds=args.seeds,
            every=args.every,
            executor=ex,
            executor_description=describe(args.workers, None),
            command=command_line(args),
            progress=_Progress(args.quiet, "reproduce"),
        )
    for c in doc["claims"]:
        said = verdict(c["holds"])
        print(f"{said:<14} {c['id']:<28} paper {c['paper']}; measured {c['measured']}")
    print(f"reproduction report: {Path(args.out) / 'report.md'}")
    return 0

"""The ``swarmpc`` command line.

Each subcommand lives in :mod:`swarmpc.commands`; this module only parses arguments and maps
errors to exit codes: 0 success, 1 a check that failed (e.g. ``verify``), 2 a user mistake
(bad scenario, bad option; one line on stderr, no traceback), 3 missing optional dependency,
130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from swarmpc.framework.core.errors import ConfigurationError, MissingDependencyError, PluginError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_DEPENDENCY, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

# subcommand -> "module:function" taking the parsed namespace and returning an exit code
_COMMANDS = {
    "check": "swarmpc.commands.scenario_cmds:cmd_check",
    "scenario": "swarmpc.commands.scenario_cmds:cmd_scenario",
    "plugins": "swarmpc.commands.plugins_cmd:cmd_plugins",
    "run": "swarmpc.commands.run_cmd:cmd_run",
    "plot": "swarmpc.commands.run_cmd:cmd_plot",
    "animate": "swarmpc.commands.animate_cmd:cmd_animate",
    "validate": "swarmpc.commands.validate_cmd:cmd_validate",
    "reproduce": "swarmpc.commands.reproduce_cmd:cmd_reproduce",
    "verify": "swarmpc.commands.verify_cmd:cmd_verify",
    "sweep": "swarmpc.commands.sweep_cmd:cmd_sweep",
    "cache": "swarmpc.commands.cache_cmd:cmd_cache",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``swarmpc``."""
    p = _Parser(prog="swarmpc", description="Model-predictive formation control of UAV swarms")
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    c = sub.add_parser("check", help="validate a scenario file and print a summary")
    c.add_argument("scenario", nargs="?", default=None, help="TOML file or shipped name")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")

    s = sub.add_parser("scenario", help="list, show or generate scenarios")
    ssub = s.add_subparsers(dest="scenario_command", required=True, parser_class=_Parser)
    ssub.add_parser("list", help="list the shipped scenarios")
    show = ssub.add_parser("show", help="print a shipped scenario as TOML")
    show.add_argument("name", nargs="?", default="paper")
    gen = ssub.add_parser(
        "generate", help="write a seeded generated scenario (large swarms, course families)"
    )
    gen.add_argument("--uavs", type=int, required=True, help="number of UAVs N (>= 1)")
    gen.add_argument(
        "--family",
        default=None,
        help="course family: forest, walls, urban, movers or mixed (default: a random field)",
    )
    gen.add_argument(
        "--obstacles", type=int, default=None, help="random field: number of obstacles M (>= 0)"
    )
    gen.add_argument("--seed", type=int, default=0, help="generator seed")
    gen.add_argument("--out", default=None, help="TOML file to write (default: stdout)")

    sub.add_parser("plugins", help="list every registered plugin and where it came from")

    r = sub.add_parser("run", help="run the closed loop on a scenario")
    r.add_argument("scenario", nargs="?", default=None, help="TOML file or shipped name")
    r.add_argument("--solver", default=None, help="solver name (default: the scenario's)")
    r.add_argument("--seed", type=int, default=None)
    r.add_argument("--out", default=None, help="result directory (default: runs/<scenario>)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--workers", type=int, default=1, help="threads for independent UAVs (identical results)"
    )
    r.add_argument("--no-figures", action="store_true", help="skip the figures")

    pl = sub.add_parser("plot", help="redraw the figures of a result directory")
    pl.add_argument("directory")
    pl.add_argument("--svg", action="store_true", help="also write SVG")

    an = sub.add_parser("animate", help="write a 3D animation (GIF, or MP4 with ffmpeg)")
    an.add_argument("directory")
    an.add_argument("--out", default=None, help="output file (default: DIR/flight.gif|mp4)")
    an.add_argument("--format", choices=("auto", "gif", "mp4"), default="auto")
    an.add_argument("--fps", type=int, default=10, help="frames per second (1..60)")
    an.add_argument("--every", type=int, default=2, help="draw every N-th sample (>= 1)")

    va = sub.add_parser(
        "validate", help="compare solvers: same MPC instances against IPOPT, and closed loops"
    )
    va.add_argument("scenario", nargs="?", default=None, help="TOML file or shipped name")
    va.add_argument(
        "--solvers",
        default="pso,pio,cmpio,apcmpio,ipopt,apcmpio+ipopt",
        help="comma-separated solver names",
    )
    va.add_argument("--seeds", type=int, default=20, help="closed-loop seeds per solver (>= 1)")
    va.add_argument("--out", default=None, help="report directory (default: validation/<scenario>)")
    va.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    va.add_argument("--workers", type=int, default=None, help="local worker processes (>= 1)")
    va.add_argument("--scheduler", default=None, help="Dask scheduler address, or 'local'")
    va.add_argument("--every", type=int, default=2, help="record every N-th step's instances")
    va.add_argument("--skip-closed-loop", action="store_true", help="same-instance part only")
    va.add_argument("--skip-instances", action="store_true", help="closed-loop part only")
    va.add_argument("--faults", action="store_true", help="communication-fault sweep instead")
    va.add_argument("--losses", default="0,0.1,0.2,0.3,0.4,0.5", help="--faults: packet-loss rates")
    va.add_argument("--delays", default="0,1,2,3,4", help="--faults: delays (steps)")
    va.add_argument(
        "--noises",
        default=None,
        help="--faults: position-noise standard deviations (m), e.g. 0,0.1,0.2; "
        "default the scenario's",
    )
    va.add_argument(
        "--resume",
        action="store_true",
        help="--faults: keep the cells already in OUT/faults.jsonl, fly the missing ones",
    )
    va.add_argument("--quiet", action="store_true", help="no progress output")

    rp = sub.add_parser(
        "reproduce", help="measure every checkable claim of the paper's section 5 (report.md)"
    )
    rp.add_argument("scenario", nargs="?", default=None, help="TOML file or shipped name")
    rp.add_argument("--seeds", type=int, default=3, help="closed-loop seeds per solver (>= 1)")
    rp.add_argument("--every", type=int, default=10, help="same instances every N-th step")
    rp.add_argument("--out", default="reproduce", help="report directory (default: reproduce)")
    rp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    rp.add_argument("--workers", type=int, default=None, help="local worker processes (>= 1)")
    rp.add_argument("--quiet", action="store_true", help="no progress output")

    ve = sub.add_parser("verify", help="re-simulate a result directory and certify its safety")
    ve.add_argument("directory")
    ve.add_argument("--json", default=None, help="also write the certificate as JSON here")

    sw = sub.add_parser("sweep", help="fly seeded courses with each solver and certify them")
    swsub = sw.add_subparsers(dest="sweep_command", required=True, parser_class=_Parser)
    sa = swsub.add_parser("safety", help="safety sweep over course families, seeds and solvers")
    # None: not given (the defaults are in swarmpc.commands.sweep_cmd; --courses refuses the
    # family options when they are given)
    sa.add_argument(
        "--families",
        default=None,
        help="comma-separated: forest, walls, urban, movers, mixed, field "
        "(default forest,walls,urban,movers)",
    )
    sa.add_argument(
        "--courses",
        default=None,
        metavar="PATH[,PATH...]",
        help="fly these scenario TOML files (a directory: its *.toml) instead of --families",
    )
    sa.add_argument("--seeds", type=int, default=None, help="courses per family (>= 1; 10)")
    sa.add_argument(
        "--first-seed", type=int, default=None, help="first seed tried per family (>= 0; 0)"
    )
    sa.add_argument("--solvers", default="apcmpio,ipopt", help="comma-separated solver names")
    sa.add_argument(
        "--uavs",
        default=None,
        help="UAVs per course (1..200; 6), or a comma-separated list (6,12): each family "
        "flown with each count",
    )
    sa.add_argument(
        "--obstacles", type=int, default=None, help="family field: obstacles per field (6)"
    )
    sa.add_argument(
        "--duration", type=float, default=None, help="seconds flown (default: the whole course)"
    )
    sa.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value of every course (repeatable)",
    )
    sa.add_argument("--workers", type=int, default=None, help="local worker processes (>= 1)")
    sa.add_argument("--scheduler", default=None, help="Dask scheduler address, or 'local'")
    sa.add_argument("--out", default="validation/safety", help="report directory")
    sa.add_argument(
        "--resume",
        action="store_true",
        help="keep the runs already journalled in --out (same code and options) and fly "
        "only the missing ones",
    )
    sa.add_argument("--quiet", action="store_true", help="no progress output")

    ca = sub.add_parser("cache", help="the disk cache of compiled kernels: info, clear")
    casub = ca.add_subparsers(dest="cache_command", required=True, parser_class=_Parser)
    casub.add_parser("info", help="where the cache is and what it holds")
    cc = casub.add_parser("clear", help="delete this version's compiled kernels")
    cc.add_argument(
        "--all-versions", action="store_true", help="also those of other swarmpc versions"
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    module, func = _COMMANDS[args.command].split(":")
    try:
        handler = getattr(importlib.import_module(module), func)
        return int(handler(args) or 0)
    except ConfigurationError as exc:
        print(f"swarmpc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except PluginError as exc:
        print(f"swarmpc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except MissingDependencyError as exc:
        print(f"swarmpc: error: {exc}", file=sys.stderr)
        return EXIT_DEPENDENCY
    except KeyboardInterrupt:
        print("swarmpc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

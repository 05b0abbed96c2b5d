"""``swarmpc check`` and ``swarmpc scenario list|show|generate``.

Errors are not caught here: a :class:`~swarmpc.framework.core.errors.ConfigurationError` reaches
:func:`swarmpc.cli.main`, which prints it as one line and exits with code 2.
"""

from __future__ import annotations

import argparse
import sys

from swarmpc.framework.control.holding import leader_states
from swarmpc.framework.control.uav_controller import reference_rows
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.courses import generate_course_text
from swarmpc.framework.io.generator import generate_scenario_text
from swarmpc.framework.io.scenario import (
    load_scenario,
    shipped_scenario_text,
    shipped_scenarios,
    summary,
)
from swarmpc.framework.io.shipped import is_shipped_name

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def cmd_check(args: argparse.Namespace) -> int:
    """Validate a scenario (file path, shipped name or None for ``paper``) and print a summary.

    Parameters
    ----------
    args
        ``args.scenario`` (str or None) and ``args.set`` (list of ``KEY=VALUE`` overrides).

    Returns
    -------
    int
        0; an invalid scenario raises :class:`ConfigurationError` (exit code 2 in the CLI).
    """
    scenario = load_scenario(getattr(args, "scenario", None), getattr(args, "set", None) or ())
    print(summary(scenario))
    # the blocked-path rule, as the closed loop will apply it (mpc.blocked_reference)
    rows = reference_rows(scenario.mpc, scenario.model, scenario.dt)
    *_, hold = leader_states(scenario, scenario.n_steps + rows)
    if hold is not None:
        print(f"note: {hold.describe()}")
    print("ok: the scenario is valid")
    return 0


def _description(name: str) -> str:
    """The ``[scenario] description`` of a shipped scenario, read without validating it."""
    try:
        data = tomllib.loads(shipped_scenario_text(name))
    except (tomllib.TOMLDecodeError, ConfigurationError) as exc:
        return f"(unreadable: {' '.join(str(exc).splitlines())})"
    section = data.get("scenario")
    desc = section.get("description", "") if isinstance(section, dict) else ""
    return desc if isinstance(desc, str) else ""


#: generator argument -> the ``scenario generate`` option that sets it (for error messages)
_GENERATE_OPTIONS = {
    "n_uav": "--uavs",
    "n_obstacles": "--obstacles",
    "seed": "--seed",
    "family": "--family",
}


def _generated_text(args: argparse.Namespace) -> tuple[str, str]:
    """The TOML text of ``scenario generate`` and what it holds (for the confirmation)."""
    family = getattr(args, "family", None)
    obstacles = getattr(args, "obstacles", None)
    if family is None:
        m = 0 if obstacles is None else obstacles
        what = f"{args.uavs} UAVs, {m} obstacles, seed {args.seed}"
        return generate_scenario_text(args.uavs, m, args.seed), what
    if obstacles is not None:
        raise ConfigurationError(
            "applies to the random field only: a course family places its own obstacles",
            "--obstacles",
        )

    what = f"{family} course, {args.uavs} UAVs, seed {args.seed}"
    return generate_course_text(family, args.uavs, args.seed), what


def _generate(args: argparse.Namespace) -> int:
    """``scenario generate``: write a seeded generated scenario or course to ``--out`` or
    stdout."""
    try:
        text, what = _generated_text(args)
    except ConfigurationError as exc:
        option = _GENERATE_OPTIONS.get(exc.path or "", exc.path)
        raise ConfigurationError(exc.reason, option, exc.source) from None
    out = getattr(args, "out", None)
    if out is None:
        sys.stdout.write(text)
        return 0
    try:
        with open(out, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise ConfigurationError(f"cannot write: {exc.strerror or exc}", "--out", out) from None
    print(f"wrote {out} ({what})")
    return 0


def cmd_scenario(args: argparse.Namespace) -> int:
    """``scenario list``: shipped names and descriptions; ``scenario show NAME``: its TOML;
    ``scenario generate --uavs N [--obstacles M | --family NAME] [--seed S] [--out FILE]``: a
    generated one.

    ``show`` prints the shipped file verbatim (comments included), so that
    ``swarmpc scenario show paper > my.toml`` gives an editable copy. ``generate`` writes the
    TOML of :func:`swarmpc.framework.io.generator.generate_scenario_text` (a random field of M
    obstacles) or, with ``--family``, of :func:`swarmpc.framework.io.courses.generate_course_text`
    to ``FILE`` (or stdout); a bad argument is reported under its option's name
    (``--uavs: must be ...``).

    Parameters
    ----------
    args
        ``args.scenario_command`` (``"list"``, ``"show"`` or ``"generate"``); for ``show``
        ``args.name``; for ``generate`` ``args.uavs``, ``args.obstacles``, ``args.family``,
        ``args.seed``, ``args.out``.

    Returns
    -------
    int
        0.
    """
    command = getattr(args, "scenario_command", None)
    if command == "list":
        names = shipped_scenarios()
        width = max((len(n) for n in names), default=0)
        for name in names:
            print(f"{name:<{width}}  {_description(name)}".rstrip())
        return 0
    if command == "show":
        name = getattr(args, "name", None) or "paper"
        if not is_shipped_name(name):  # a file: `show` prints shipped scenarios only
            raise ConfigurationError(
                f"prints a shipped scenario (allowed: {', '.join(shipped_scenarios())}), "
                f"not a file; `swarmpc check {name}` validates and summarises a scenario file",
                "scenario show",
            )
        sys.stdout.write(shipped_scenario_text(name))
        return 0
    if command == "generate":
        return _generate(args)
    raise ConfigurationError(
        f"unknown scenario subcommand {command!r} (allowed: list, show, generate)", "scenario"
    )

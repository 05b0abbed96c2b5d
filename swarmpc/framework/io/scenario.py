"""Scenario files: the TOML description of one closed-loop run (paper section 5, Tables 2-8).

A scenario says which model flies, how the virtual leader moves, where the UAVs start, which
formation they hold when, which obstacles stand in the way, how the MPC is set up and which
solver optimises it. It is read from TOML (``tomllib``), validated completely before anything
runs, and written back with :func:`dump_scenario`.

File format (units are part of the key names: ``_m`` metres, ``_mps`` m/s, ``_mps2`` m/s^2,
``_s`` seconds, ``_deg`` degrees, ``_degps`` degrees per second)::

    [scenario]            name, description (optional), duration_s (> 0), dt_s (> 0, duration
                          a multiple of it), seed (integer >= 0, default 0)
    [model]               kind (a registered model, default "semi_decoupled") + the model's keys
    [leader]              x_m, y_m, z_m, v_mps, psi_deg, lambda_mps (default 0)
    [[leader.segments]]   t_start_s, t_end_s, v_mps, yaw_rate_degps, climb_rate_mps
                          (contiguous, from 0 to at least duration_s; Table 3)
    [[uavs]]              name (default "UAV<i>"), x_m, y_m, z_m, v_mps, psi_deg,
                          lambda_mps (default 0)  (Table 2); each UAV starts outside every
                          obstacle and at least 2 R^p from every other UAV
    [[formation]]         t_start_s, t_end_s, shape, offsets_m = [[x, y, z], ...] (one row per
                          UAV, leader body frame; contiguous, from 0 to at least duration_s)
    [[obstacles]]         kind (a registered obstacle) + that kind's keys; name (unique,
                          default "<kind> <i>"); a cylinder's height_m may be inf;
                          optional velocity_mps = [vx, vy, vz]: a moving obstacle (constant
                          velocity known to the UAVs; the geometry given is the one at t = 0)
    [mpc]                 any field of :class:`~swarmpc.framework.core.settings.MPCSettings` under
                          its own name (tuples as arrays); absent fields take their defaults
    [solver]              name (a registered solver, default "apcmpio")
    [solver.options]      free-form table handed to the solver
    [faults]              optional communication faults: packet_loss, delay_steps,
                          position_noise_m, max_plan_age_steps, seed
                          (:mod:`swarmpc.framework.mission.faults`)
    [workspace]           optional bounds of the flyable space (m): x_min_m, x_max_m, y_min_m,
                          y_max_m, z_min_m (the ground), z_max_m (the ceiling); a missing key
                          is an unbounded side; every UAV must start inside the bounds
                          (:mod:`swarmpc.framework.mission.workspace`)

Sanity bounds (they keep every computed distance finite; no real mission comes near them):
at most 1,000,000 samples (``duration_s / dt_s``), ``dt_s <= 3600``, prediction horizons of at
most 1000 samples, coordinates and formation offsets within +-1e7 m, leader speeds and climb
rates within +-1e4 m/s.

Every error is a :class:`~swarmpc.framework.core.errors.ConfigurationError` whose text is one line,
``<file>: <key path>: <what is wrong>`` (e.g. ``paper.toml: obstacles[2].radius_m: must be >
0, got -41.0``); unknown keys and sections get a did-you-mean suggestion and the allowed names.

This module holds :class:`Scenario` and the public readers and writers; the work is done by
:mod:`~swarmpc.framework.io.sections` (each section validated),
:mod:`~swarmpc.framework.io.overrides` (the ``--set`` language),
:mod:`~swarmpc.framework.io.shipped` (the shipped scenarios) and
:mod:`~swarmpc.framework.io.toml_writer` (the TOML layout of :func:`dump_scenario`).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import one_line, show
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.overrides import OVERRIDE_SOURCE, apply_overrides, blame_override
from swarmpc.framework.io.sections import (
    DEFAULT_MODEL,
    DEFAULT_SOLVER,
    clean_degree_keys,
    deg_out,
    obstacle_table,
    read_sections,
)
from swarmpc.framework.io.shipped import (
    DEFAULT_SCENARIO,
    is_shipped_name,
    shipped_scenario_text,
    shipped_scenarios,
)
from swarmpc.framework.io.toml_writer import table_to_toml
from swarmpc.framework.mission.faults import FaultSettings
from swarmpc.framework.mission.formation import FormationSchedule
from swarmpc.framework.mission.leader import VirtualLeader
from swarmpc.framework.mission.workspace import UNBOUNDED, Workspace

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "DEFAULT_MODEL",
    "DEFAULT_SCENARIO",
    "DEFAULT_SOLVER",
    "Scenario",
    "dump_scenario",
    "load_scenario",
    "parse_scenario",
    "scenario_from_dict",
    "scenario_from_table",
    "scenario_to_dict",
    "shipped_scenario_text",
    "shipped_scenarios",
    "summary",
    "table_to_toml",
    "toml_table",
]


# --------------------------------------------------------------------------- the scenario


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: everything a closed-loop run needs, in SI units and radians.

    Attributes
    ----------
    name, description
        Identification (``[scenario]``).
    duration, dt
        Simulated time and sample period tau (s); ``duration`` is a multiple of ``dt``.
    seed
        Seed of the run's random generator (integer >= 0).
    model
        The motion model instance (``[model]``).
    leader
        The virtual leader (``[leader]``, Tables 2 and 3).
    uav_names
        One name per UAV, in file order.
    initial_states
        Shape (n_uav, 6), model state order ``[x, y, v, psi (rad), z, lambda]`` (read-only).
    formation
        The formation schedule (``[[formation]]``, Table 4).
    obstacles
        Obstacle instances, in file order (``[[obstacles]]``, Table 6).
    mpc
        MPC settings (``[mpc]``, Tables 7 and 8).
    solver_name, solver_options
        Registered solver name and its free-form options (``[solver]``).
    faults
        Communication faults (``[faults]``, :mod:`swarmpc.framework.mission.faults`; default none).
    workspace
        Bounds of the flyable space (``[workspace]``, :mod:`swarmpc.framework.mission.workspace`;
        default unbounded, as in the paper).
    source
        Where the scenario came from: a file path, a shipped scenario's name, or None.

    Notes
    -----
    Two scenarios are equal when :func:`scenario_to_dict` gives equal dicts (``source`` is not
    compared). Instances are picklable (they are sent to worker processes).
    """

    name: str
    description: str
    duration: float
    dt: float
    seed: int
    model: Any
    leader: VirtualLeader
    uav_names: tuple[str, ...]
    initial_states: np.ndarray
    formation: FormationSchedule
    obstacles: tuple[Any, ...]
    mpc: MPCSettings
    solver_name: str
    solver_options: dict[str, Any]
    source: str | None = None
    faults: FaultSettings = dataclasses.field(default_factory=FaultSettings)
    workspace: Workspace = UNBOUNDED

    @property
    def n_uav(self) -> int:
        """Number of UAVs."""
        return len(self.uav_names)

    @property
    def n_steps(self) -> int:
        """Number of MPC steps, ``round(duration / dt)`` (paper: 200)."""
        return round(self.duration / self.dt)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scenario):
            return NotImplemented
        return scenario_to_dict(self) == scenario_to_dict(other)

    __hash__ = None  # type: ignore[assignment]


# --------------------------------------------------------------------------- public API


def scenario_from_dict(raw: Mapping[str, Any], source: str | None = None) -> Scenario:
    """Validate a scenario given as the dict a TOML file parses to.

    Parameters
    ----------
    raw
        The parsed TOML document (see the module docstring for its format).
    source
        File name used in error messages and stored in :attr:`Scenario.source`.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigurationError
        On any invalid or unknown entry; the message is one line naming ``source`` and the key.
    """
    try:
        fields = read_sections(raw)
    except ConfigurationError as exc:
        path = one_line(exc.path) if exc.path else None
        raise ConfigurationError(one_line(exc.reason), path, source) from None
    return Scenario(**fields, source=source)


def parse_scenario(text: str, source: str | None = None, overrides: Sequence[str] = ()) -> Scenario:
    """Parse and validate scenario TOML text.

    Parameters
    ----------
    text
        TOML document.
    source
        Name used in error messages and stored in :attr:`Scenario.source`.
    overrides
        ``"dotted.key=value"`` strings applied before validation (see :func:`load_scenario`).

    Returns
    -------
    Scenario
    """
    return _parse_text(text, source, source, overrides)


def toml_table(text: str, source: str | None = None) -> dict[str, Any]:
    """The TOML document ``text`` as a table; ConfigurationError ``invalid TOML: ...`` naming
    ``source`` (a file) when it does not parse."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = " ".join(str(exc).splitlines())
        raise ConfigurationError(f"invalid TOML: {msg}", None, source) from None


def _parse_text(
    text: str, display: str | None, source: str | None, overrides: Sequence[str]
) -> Scenario:
    scenario = scenario_from_table(toml_table(text, display), display, overrides)
    return dataclasses.replace(scenario, source=source)


def scenario_from_table(
    raw: Mapping[str, Any], source: str | None = None, overrides: Sequence[str] = ()
) -> Scenario:
    """:func:`scenario_from_dict` after the ``--set`` ``overrides`` (``"dotted.key=value"``,
    see :func:`load_scenario`) are applied to a copy of the TOML-shaped table ``raw``.

    Raises
    ------
    ConfigurationError
        A malformed override, or an invalid value; an error caused by an override names
        the override as its source.
    """
    raw = copy.deepcopy(dict(raw))
    keys = apply_overrides(raw, overrides)
    try:
        return scenario_from_dict(raw, source)
    except ConfigurationError as exc:
        if keys and blame_override(exc, keys):
            raise ConfigurationError(exc.reason, exc.path, OVERRIDE_SOURCE) from None
        raise


def load_scenario(
    source: str | os.PathLike[str] | None = None, overrides: Sequence[str] = ()
) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source
        None: the shipped ``"paper"`` scenario. A bare name (no path separator, no ``.toml``
        suffix): the shipped scenario of that name (an existing file of that name is read if no
        such scenario is shipped). Anything else: the path of a TOML file.
    overrides
        ``"dotted.key=value"`` strings applied to the parsed document before validation. The
        value is parsed as a TOML value, or taken as a bare string when that fails
        (``solver.name=ipopt``); arrays of tables are indexed with ``[i]``
        (``obstacles[2].radius_m=50``). Missing tables are created; array indices must exist.

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigurationError
        Unknown shipped name, missing / unreadable file, TOML syntax error (with line and
        column), bad override key, or any invalid entry. The message is one line: ``<file>:
        <key path>: <what is wrong>``; errors in overridden keys name ``--set`` as the file.

    Examples
    --------
    >>> s = load_scenario(overrides=["mpc.horizon_short=3"])  # doctest: +SKIP
    >>> s.mpc.horizon_short  # doctest: +SKIP
    3
    """
    if source is None:
        source = DEFAULT_SCENARIO
    if isinstance(source, str) and is_shipped_name(source):
        if source in shipped_scenarios() or not os.path.isfile(source):
            text = shipped_scenario_text(source)
            return _parse_text(text, f"{source}.toml (shipped)", source, overrides)
    path = os.fspath(source)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        raise ConfigurationError("no such file", None, path) from None
    except OSError as exc:
        raise ConfigurationError(f"cannot read: {exc.strerror or exc}", None, path) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigurationError(f"not UTF-8 text ({exc.reason})", None, path) from None
    return _parse_text(text, path, path, overrides)


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The TOML-shaped dict of a scenario (the format :func:`scenario_from_dict` reads).

    Angles are written in degrees (rounded to 12 significant digits), every number as a float
    except integers of the format (seed, horizons), ``uav_activation_distance`` omitted when
    None, ``[faults]`` only when active and ``[workspace]`` only with its finite sides (not at
    all when unbounded).
    """
    leader = s.leader
    x0 = leader.initial
    leader_table: dict[str, Any] = {
        "x_m": float(x0[0]),
        "y_m": float(x0[1]),
        "z_m": float(x0[4]),
        "v_mps": float(x0[2]),
        "psi_deg": deg_out(float(x0[3])),
        "lambda_mps": float(x0[5]),
        "segments": [
            {
                "t_start_s": seg.t_start,
                "t_end_s": seg.t_end,
                "v_mps": seg.v,
                "yaw_rate_degps": deg_out(seg.yaw_rate),
                "climb_rate_mps": seg.climb_rate,
            }
            for seg in leader.segments
        ],
    }
    kin = [s.model.kinematic_state(st) for st in s.initial_states]  # x, y, v, psi, z, lambda
    uavs = [
        {
            "name": name,
            "x_m": float(st[0]),
            "y_m": float(st[1]),
            "z_m": float(st[4]),
            "v_mps": float(st[2]),
            "psi_deg": deg_out(float(st[3])),
            "lambda_mps": float(st[5]),
        }
        for name, st in zip(s.uav_names, kin, strict=True)
    ]
    formation = [
        {
            "t_start_s": p.t_start,
            "t_end_s": p.t_end,
            "shape": p.shape,
            "offsets_m": [[float(c) for c in row] for row in p.offsets],
        }
        for p in s.formation.phases
    ]
    mpc: dict[str, Any] = {}
    for f in dataclasses.fields(MPCSettings):
        value = getattr(s.mpc, f.name)
        if value is None:
            continue
        mpc[f.name] = list(value) if isinstance(value, tuple) else value
    return {
        "scenario": {
            "name": s.name,
            "description": s.description,
            "duration_s": float(s.duration),
            "dt_s": float(s.dt),
            "seed": int(s.seed),
        },
        "model": clean_degree_keys(s.model.to_config()),
        "leader": leader_table,
        "uavs": uavs,
        "formation": formation,
        "obstacles": [obstacle_table(o) for o in s.obstacles],
        "mpc": mpc,
        "solver": {"name": s.solver_name, "options": copy.deepcopy(s.solver_options)},
        **({"faults": s.faults.to_config()} if s.faults.active else {}),
        **({"workspace": s.workspace.to_config()} if s.workspace.bounded else {}),
    }


def dump_scenario(s: Scenario) -> str:
    """TOML text of a scenario; :func:`parse_scenario` reads it back to an equal scenario.

    Floats are written as floats and infinite heights as ``inf``; the text is stable
    (``dump(parse(dump(s))) == dump(s)``). Comments of the original file are not kept.
    """
    head = f"# swarmpc scenario '{s.name}' (written by swarmpc; units in the key names)"
    return table_to_toml(scenario_to_dict(s), head)


def _source_label(source: str | None) -> str:
    if source is None:
        return "(in memory)"
    return f"{source} (shipped)" if is_shipped_name(source) else source


def _safety_text(steps: int, dt: float) -> str:
    """The safety horizon N_s as :func:`summary` prints it."""
    if steps == 0:
        return "safety 0 (hard rows on N_p only)"
    return f"safety {steps} ({steps * dt:g} s)"


def summary(s: Scenario) -> str:
    """A short human-readable summary of a scenario (printed by ``swarmpc check``)."""
    kinds: dict[str, int] = {}
    for o in s.obstacles:
        kind = getattr(o, "kind", type(o).__name__)
        kinds[kind] = kinds.get(kind, 0) + 1
    obstacles = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())) or "none"
    phases = ", ".join(
        f"{p.shape} [{p.t_start:g}, {p.t_end:g}"
        + ("]" if i == len(s.formation.phases) - 1 else ")")
        + " s"
        for i, p in enumerate(s.formation.phases)
    )
    opts = ", ".join(f"{k}={show(v)}" for k, v in s.solver_options.items()) or "defaults"
    m = s.mpc
    lines = [
        f"scenario   {s.name}" + (f": {s.description}" if s.description else ""),
        f"source     {_source_label(s.source)}",
        f"model      {getattr(s.model, 'name', type(s.model).__name__)}",
        f"UAVs       {s.n_uav} ({', '.join(s.uav_names)})",
        f"obstacles  {len(s.obstacles)} ({obstacles})",
        f"time       {s.duration:g} s = {s.n_steps} steps of dt = {s.dt:g} s, seed {s.seed}",
        f"solver     {s.solver_name} (options: {opts})",
        f"horizons   prediction {m.horizon_long} (long) / {m.horizon_short} (short), "
        f"control {m.control_horizon}, " + _safety_text(m.safety_steps(s.dt), s.dt),
        f"formation  {phases}",
        f"leader     {len(s.leader.segments)} segments",
    ]
    if s.workspace.bounded:
        lines.append(f"workspace  {s.workspace.describe()}")
    return "\n".join(lines)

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
                          lambda_mps (default 0)  (Table 2)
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
"""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import math
import os
import re
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import (
    check_choice,
    check_keys,
    float_value,
    join,
    one_line,
    read_number,
    read_string,
    show,
    suggest,
    table_at,
    tables_at,
    type_name,
    unknown,
)
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.mission.faults import FaultSettings
from swarmpc.framework.mission.formation import FormationPhase, FormationSchedule
from swarmpc.framework.mission.leader import LeaderSegment, VirtualLeader
from swarmpc.framework.mission.workspace import KEYS as WORKSPACE_KEYS
from swarmpc.framework.mission.workspace import UNBOUNDED, Workspace

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "DEFAULT_SCENARIO",
    "Scenario",
    "dump_scenario",
    "load_scenario",
    "parse_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "shipped_scenario_text",
    "shipped_scenarios",
    "summary",
    "toml_table",
]

#: the shipped scenario loaded when no source is given
DEFAULT_SCENARIO = "paper"
#: model kind used when the file has no ``[model]`` section
DEFAULT_MODEL = "semi_decoupled"
#: solver used when the file has no ``[solver]`` section
DEFAULT_SOLVER = "apcmpio"

_SECTIONS = (
    "scenario",
    "model",
    "leader",
    "uavs",
    "formation",
    "obstacles",
    "mpc",
    "solver",
    "faults",
    "workspace",
)
_SCENARIO_KEYS = ("name", "description", "duration_s", "dt_s", "seed")
_LEADER_KEYS = ("x_m", "y_m", "z_m", "v_mps", "psi_deg", "lambda_mps", "segments")
_SEGMENT_KEYS = ("t_start_s", "t_end_s", "v_mps", "yaw_rate_degps", "climb_rate_mps")
_UAV_KEYS = ("name", "x_m", "y_m", "z_m", "v_mps", "psi_deg", "lambda_mps")
_FORMATION_KEYS = ("t_start_s", "t_end_s", "shape", "offsets_m")
_SOLVER_KEYS = ("name", "options")
_TIME_TOL = 1e-9
#: sanity bounds (module docstring): samples of a run, dt (s), horizon, coordinates (m),
#: leader speeds (m/s)
_MAX_STEPS = 1_000_000
_MAX_DT_S = 3600.0
_MAX_HORIZON = 1000
_MAX_COORD_M = 1.0e7
_MAX_SPEED_MPS = 1.0e4
#: TOML integers are 64-bit signed
_INT64 = (-(2**63), 2**63 - 1)
_OVERRIDE_SOURCE = "--set"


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


# --------------------------------------------------------------------------- value helpers


def _round_deg(value: float) -> float:
    """Degrees written back from radians, rounded to 12 significant digits.

    ``radians`` then ``degrees`` is not always the identity in floating point; rounding makes
    ``load(dump(load(x)))`` equal ``load(x)`` exactly.
    """
    return float(f"{value:.12g}")


def _deg_out(rad: float) -> float:
    return _round_deg(math.degrees(rad))


def _clean_degree_keys(table: dict[str, Any]) -> dict[str, Any]:
    """Round the values of keys in degrees (``*_deg``, ``*_degps``) of a plugin's table."""
    out = {}
    for key, value in table.items():
        if (
            (key.endswith("_deg") or key.endswith("_degps"))
            and isinstance(value, float)
            and math.isfinite(value)
        ):
            value = _round_deg(value)
        out[key] = value
    return out


def _check_integers(node: Any, path: str) -> None:
    """Reject integers outside TOML's 64-bit range (TOML 1.0; ``tomllib`` reads any size, and
    ``float()`` of a huge one overflows)."""
    if isinstance(node, Mapping):
        for key, value in node.items():
            _check_integers(value, join(path, str(key)))
    elif isinstance(node, list):
        for j, value in enumerate(node):
            _check_integers(value, f"{path}[{j}]")
    elif isinstance(node, int) and not _INT64[0] <= node <= _INT64[1]:  # bool is in range
        raise ConfigurationError(
            f"integer outside the 64-bit range of TOML, got {show(node)}", path or None
        )


def _registered(registry: Any, kind: str, name: Any, path: str, *, load: bool = True) -> Any:
    """Class registered under ``name`` (None unless ``load``), or a ConfigurationError listing
    the known names."""
    known = registry.names()
    if not isinstance(name, str) or name not in known:
        if isinstance(name, str):
            raise ConfigurationError(unknown(kind, known, name, named=True), path)
        raise ConfigurationError(f"unknown {kind} {show(name)} (allowed: {', '.join(known)})", path)
    return registry.get(name) if load else None


def _plugin_call(fn: Any, path: str, *args: Any) -> Any:
    """Call a plugin's ``from_config``; a non-configuration error becomes one, naming ``path``."""
    try:
        return fn(*args)
    except ConfigurationError:
        raise
    except (TypeError, ValueError, KeyError, ArithmeticError) as exc:
        raise ConfigurationError(f"invalid table: {exc}".replace("\n", " "), path) from exc


# --------------------------------------------------------------------------- sections


def _parse_header(raw: Mapping[str, Any]) -> tuple[str, str, float, float, int]:
    sec = table_at(raw, "scenario", "", required=True)
    assert sec is not None
    check_keys(sec, _SCENARIO_KEYS, "scenario", "key")
    name = read_string(sec, "name", "scenario")
    description = read_string(sec, "description", "scenario", default="", nonempty=False)
    duration = read_number(sec, "duration_s", "scenario", cond="> 0")
    dt = read_number(sec, "dt_s", "scenario", cond="> 0")
    if dt > _MAX_DT_S:
        raise ConfigurationError(
            f"must be at most {_MAX_DT_S:g} s (a sanity bound), got {dt!r}", "scenario.dt_s"
        )
    samples = duration / dt
    if not samples <= _MAX_STEPS + 0.5:  # also catches inf: round() would overflow
        # blame the duration when no admissible dt could make it short enough
        key = "duration_s" if duration > _MAX_STEPS * _MAX_DT_S else "dt_s"
        raise ConfigurationError(
            f"duration_s={duration!r} s gives {samples:.6g} samples of dt_s={dt!r} s, at most "
            f"{_MAX_STEPS} are allowed (a sanity bound)",
            f"scenario.{key}",
        )
    n = round(samples)
    if n < 1 or abs(n * dt - duration) > _TIME_TOL * max(1.0, duration):
        raise ConfigurationError(
            f"must be a multiple of dt_s={dt!r} s (within 1e-9), got {duration!r} s "
            f"({duration / dt:.6g} samples)",
            "scenario.duration_s",
        )
    seed = sec.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigurationError(
            f"must be an integer >= 0, got {show(seed)} ({type_name(seed)})", "scenario.seed"
        )
    return name, description, duration, dt, seed


def _parse_model(raw: Mapping[str, Any]) -> Any:
    sec = table_at(raw, "model", "", required=False)
    if sec is None:
        return registry.models.get(DEFAULT_MODEL)()
    if "kind" not in sec:
        raise ConfigurationError(
            f"missing required key (allowed: {', '.join(registry.models.names())})", "model.kind"
        )
    cls = _registered(registry.models, "model kind", sec["kind"], "model.kind")
    return _plugin_call(cls.from_config, "model", sec, "model")


def _check_coverage(
    intervals: Sequence[tuple[float, float]], path: str, what: str, duration: float
) -> None:
    """Contiguous, ordered intervals from 0 s to at least ``duration`` (paths ``path[i].*``)."""
    for i, (t0, t1) in enumerate(intervals):
        if not t1 > t0:
            raise ConfigurationError(
                f"must be greater than t_start_s={t0!r}, got {t1!r}", f"{path}[{i}].t_end_s"
            )
        if i == 0 and abs(t0) > _TIME_TOL:
            raise ConfigurationError(
                f"the first {what} must start at 0 s to cover [0, {duration:g}] s, got {t0!r}",
                f"{path}[0].t_start_s",
            )
        if i > 0:
            prev = intervals[i - 1][1]
            if abs(t0 - prev) > _TIME_TOL * max(1.0, abs(prev)):
                gap = "a gap" if t0 > prev else "an overlap"
                raise ConfigurationError(
                    f"must equal the previous {what}'s t_end_s={prev!r} ({gap} otherwise), "
                    f"got {t0!r}",
                    f"{path}[{i}].t_start_s",
                )
    last = len(intervals) - 1
    if intervals[last][1] < duration - _TIME_TOL * max(1.0, duration):
        raise ConfigurationError(
            f"the {what}s must cover [0, {duration:g}] s (scenario.duration_s), but the last "
            f"ends at {intervals[last][1]!r} s",
            f"{path}[{last}].t_end_s",
        )


def _parse_leader(raw: Mapping[str, Any], duration: float, dt: float) -> VirtualLeader:
    sec = table_at(raw, "leader", "", required=True)
    assert sec is not None
    check_keys(sec, _LEADER_KEYS, "leader", "key")
    x = read_number(sec, "x_m", "leader", bound=_MAX_COORD_M)
    y = read_number(sec, "y_m", "leader", bound=_MAX_COORD_M)
    z = read_number(sec, "z_m", "leader", bound=_MAX_COORD_M)
    v = read_number(sec, "v_mps", "leader", cond=">= 0", bound=_MAX_SPEED_MPS)
    psi = math.radians(read_number(sec, "psi_deg", "leader"))
    lam = read_number(sec, "lambda_mps", "leader", default=0.0, bound=_MAX_SPEED_MPS)
    rows = tables_at(sec, "segments", "leader", required=True, header="leader.segments")
    if not rows:
        raise ConfigurationError(
            "at least one segment is required ([[leader.segments]])", "leader.segments"
        )
    segments = []
    intervals = []
    for i, row in enumerate(rows):
        p = f"leader.segments[{i}]"
        check_keys(row, _SEGMENT_KEYS, p, "key")
        t0 = read_number(row, "t_start_s", p)
        t1 = read_number(row, "t_end_s", p)
        sv = read_number(row, "v_mps", p, cond=">= 0", bound=_MAX_SPEED_MPS)
        yaw = read_number(row, "yaw_rate_degps", p, default=0.0)
        climb = read_number(row, "climb_rate_mps", p, default=0.0, bound=_MAX_SPEED_MPS)
        intervals.append((t0, t1))
        segments.append((t0, t1, sv, math.radians(yaw), climb))
    _check_coverage(intervals, "leader.segments", "segment", duration)
    first = segments[0]
    if abs(v - first[2]) > 1e-9 * max(1.0, abs(first[2])):
        raise ConfigurationError(
            f"must equal the first segment's v_mps={first[2]!r} (the leader flies its active "
            f"segment's speed), got {v!r}",
            "leader.v_mps",
        )
    if abs(lam - first[4]) > 1e-9 * max(1.0, abs(first[4])):
        raise ConfigurationError(
            f"must equal the first segment's climb_rate_mps={first[4]!r} (the leader climbs at "
            f"its active segment's rate), got {lam!r}",
            "leader.lambda_mps",
        )
    segs = [
        LeaderSegment(t_start=a, t_end=b, v=c, yaw_rate=d, climb_rate=e)
        for a, b, c, d, e in segments
    ]
    return VirtualLeader(np.array([x, y, v, psi, z, lam]), segs, dt)


def _parse_uavs(raw: Mapping[str, Any], model: Any) -> tuple[tuple[str, ...], np.ndarray]:
    rows = tables_at(raw, "uavs", "", required=True, header="uavs")
    if not rows:
        raise ConfigurationError("at least one UAV is required ([[uavs]])", "uavs")
    names: list[str] = []
    states = []
    v_band, l_band = model.speed_bounds()
    for i, row in enumerate(rows):
        p = f"uavs[{i}]"
        check_keys(row, _UAV_KEYS, p, "key")
        name = read_string(row, "name", p, default=f"UAV{i + 1}")
        if name in names:
            raise ConfigurationError(
                f"duplicate UAV name '{name}' (also uavs[{names.index(name)}]); names must be "
                "unique",
                f"{p}.name",
            )
        names.append(name)
        x = read_number(row, "x_m", p, bound=_MAX_COORD_M)
        y = read_number(row, "y_m", p, bound=_MAX_COORD_M)
        z = read_number(row, "z_m", p, bound=_MAX_COORD_M)
        v = read_number(row, "v_mps", p)
        psi = math.radians(read_number(row, "psi_deg", p))
        lam = read_number(row, "lambda_mps", p, default=0.0)
        if v_band is not None and not (v_band[0] <= v <= v_band[1]):
            raise ConfigurationError(
                f"must be inside the model's speed bounds [{v_band[0]:g}, {v_band[1]:g}] m/s, "
                f"got {v!r}",
                f"{p}.v_mps",
            )
        if l_band is not None and not (l_band[0] <= lam <= l_band[1]):
            raise ConfigurationError(
                f"must be inside the model's vertical speed bounds [{l_band[0]:g}, "
                f"{l_band[1]:g}] m/s, got {lam!r}",
                f"{p}.lambda_mps",
            )
        states.append(model.state_from_kinematics(np.array([x, y, z]), v, psi, lam))
    arr = np.array(states, dtype=float)
    arr.setflags(write=False)
    return tuple(names), arr


def _parse_offsets(value: Any, path: str, n_uav: int) -> np.ndarray:
    if not isinstance(value, list):
        raise ConfigurationError(
            f"must be an array of [x, y, z] rows (m), got {show(value)} ({type_name(value)})", path
        )
    if len(value) != n_uav:
        raise ConfigurationError(
            f"must have one [x, y, z] row per UAV ({n_uav} in [[uavs]]), got {len(value)} rows",
            path,
        )
    out = np.empty((n_uav, 3))
    for j, row in enumerate(value):
        if not isinstance(row, list) or len(row) != 3:
            raise ConfigurationError(
                f"must be [x, y, z] (3 numbers, m), got {show(row)}", f"{path}[{j}]"
            )
        for c, comp in enumerate(row):
            out[j, c] = float_value(comp, f"{path}[{j}][{c}]", bound=_MAX_COORD_M)
    return out


def _parse_formation(raw: Mapping[str, Any], n_uav: int, duration: float) -> FormationSchedule:
    rows = tables_at(raw, "formation", "", required=True, header="formation")
    if not rows:
        raise ConfigurationError("at least one phase is required ([[formation]])", "formation")
    phases = []
    intervals = []
    for i, row in enumerate(rows):
        p = f"formation[{i}]"
        check_keys(row, _FORMATION_KEYS, p, "key")
        t0 = read_number(row, "t_start_s", p)
        t1 = read_number(row, "t_end_s", p)
        shape = read_string(row, "shape", p)
        if "offsets_m" not in row:
            raise ConfigurationError(
                "missing required key (one [x, y, z] row per UAV)", f"{p}.offsets_m"
            )
        offsets = _parse_offsets(row["offsets_m"], f"{p}.offsets_m", n_uav)
        intervals.append((t0, t1))
        phases.append((t0, t1, shape, offsets))
    _check_coverage(intervals, "formation", "phase", duration)
    return FormationSchedule(
        [FormationPhase(t_start=a, t_end=b, shape=s, offsets=o) for a, b, s, o in phases],
        duration,
    )


def _velocity(value: Any, path: str) -> tuple[float, float, float] | None:
    """``velocity_mps = [vx, vy, vz]`` of a moving obstacle (any kind; optional)."""
    if value is None:
        return None
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ConfigurationError(
            f"must be a list of 3 numbers [vx, vy, vz] (m/s), got {value!r}", path
        )
    v = tuple(float_value(x, f"{path}[{j}]") for j, x in enumerate(value))
    return None if not any(v) else v  # type: ignore[return-value]


def _obstacle_table(o: Any) -> dict[str, Any]:
    table = _clean_degree_keys(o.to_config())
    if o.moving:
        table["velocity_mps"] = [float(x) for x in o.velocity]
    return table


def _parse_obstacles(raw: Mapping[str, Any]) -> tuple[Any, ...]:
    rows = tables_at(raw, "obstacles", "", required=False, header="obstacles")
    out = []
    names: list[str] = []
    for i, row in enumerate(rows):
        p = f"obstacles[{i}]"
        if "kind" not in row:
            raise ConfigurationError(
                f"missing required key (allowed: {', '.join(registry.obstacles.names())})",
                f"{p}.kind",
            )
        cls = _registered(registry.obstacles, "obstacle kind", row["kind"], f"{p}.kind")
        table = dict(row)
        table.setdefault("name", f"{row['kind']} {i}")
        velocity = _velocity(table.pop("velocity_mps", None), f"{p}.velocity_mps")
        obstacle = _plugin_call(cls.from_config, p, table, p)
        if velocity is not None:
            obstacle = obstacle.with_velocity(velocity)
        name = getattr(obstacle, "name", table["name"])
        if name in names:
            raise ConfigurationError(
                f"duplicate obstacle name '{name}' (also obstacles[{names.index(name)}]); names "
                "must be unique",
                f"{p}.name",
            )
        names.append(name)
        out.append(obstacle)
    return tuple(out)


def _describe(tp: Any) -> str:
    """What a value of annotation ``tp`` must look like in TOML."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a finite number"
    if tp is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"an array, each element {_describe(args[0])}"
        return f"an array of {len(args)} elements, each {_describe(args[0])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_describe(a) for a in args if a is not type(None))
    return getattr(tp, "__name__", str(tp))


def _convert(value: Any, tp: Any, path: str) -> Any:
    """Check ``value`` (from TOML) against the annotation ``tp`` and convert it."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)

    def wrong() -> ConfigurationError:
        return ConfigurationError(
            f"must be {_describe(tp)}, got {show(value)} ({type_name(value)})", path
        )

    if tp is bool:
        if not isinstance(value, bool):
            raise wrong()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise wrong()
        return value
    if tp is float:
        return float_value(value, path)
    if tp is str:
        if not isinstance(value, str):
            raise wrong()
        return value
    if origin is Literal:
        return check_choice(value, path, args)
    if origin is tuple:
        if not isinstance(value, list):
            raise wrong()
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{j}]") for j, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigurationError(
                f"must be {_describe(tp)}, got {len(value)} elements: {show(value)}", path
            )
        return tuple(
            _convert(v, a, f"{path}[{j}]") for j, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return _convert(value, inner[0], path)
        for a in inner:
            try:
                return _convert(value, a, path)
            except ConfigurationError:
                continue
        raise wrong()
    return value  # an annotation this parser does not know: MPCSettings validates it


def _mpc_fields() -> dict[str, Any]:
    hints = typing.get_type_hints(MPCSettings)
    return {f.name: hints[f.name] for f in dataclasses.fields(MPCSettings) if f.init}


def _parse_mpc(raw: Mapping[str, Any]) -> MPCSettings:
    sec = table_at(raw, "mpc", "", required=False) or {}
    fields = _mpc_fields()
    check_keys(sec, list(fields), "mpc", "key")
    kwargs = {key: _convert(value, fields[key], f"mpc.{key}") for key, value in sec.items()}
    try:
        mpc = MPCSettings(**kwargs)
    except ConfigurationError as exc:
        path = exc.path or "mpc"
        if not (path == "mpc" or path.startswith("mpc.")):
            path = f"mpc.{path}"
        raise ConfigurationError(exc.reason, path) from None
    for name in ("horizon_long", "horizon_short"):
        if getattr(mpc, name) > _MAX_HORIZON:
            raise ConfigurationError(
                f"must be at most {_MAX_HORIZON} samples (a sanity bound), got "
                f"{show(getattr(mpc, name))}",
                f"mpc.{name}",
            )
    return mpc


def _parse_solver(raw: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    sec = table_at(raw, "solver", "", required=False)
    if sec is None:
        return DEFAULT_SOLVER, {}
    check_keys(sec, _SOLVER_KEYS, "solver", "key")
    if "name" not in sec:
        raise ConfigurationError(
            f"missing required key (allowed: {', '.join(registry.solvers.names())})",
            "solver.name",
        )
    name = sec["name"]
    _registered(registry.solvers, "solver", name, "solver.name", load=False)
    options = table_at(sec, "options", "solver", required=False) or {}
    return name, copy.deepcopy(options)


def _parse_workspace(
    raw: Mapping[str, Any], model: Any, names: Sequence[str], states: np.ndarray
) -> Workspace:
    """The optional ``[workspace]`` table; every UAV must start inside the bounds."""
    sec = table_at(raw, "workspace", "", required=False)
    if sec is None:
        return UNBOUNDED
    check_keys(sec, WORKSPACE_KEYS, "workspace", "key")
    sides = {
        key: float_value(sec[key], f"workspace.{key}", bound=_MAX_COORD_M)
        for key in WORKSPACE_KEYS
        if key in sec
    }
    ws = Workspace(**{key[: -len("_m")]: value for key, value in sides.items()})
    columns = model.position_indices  # x, y, z in the state
    for axis, col in zip("xyz", columns, strict=True):
        start = states[:, col]
        for key, j, op in (
            (f"{axis}_min_m", int(np.argmin(start)), "<="),
            (f"{axis}_max_m", int(np.argmax(start)), ">="),
        ):
            if key not in sides:
                continue
            inside = start[j] >= sides[key] if op == "<=" else start[j] <= sides[key]
            if not inside:
                raise ConfigurationError(
                    f"must be {op} {start[j]:g} ({names[j]} starts at {axis} = {start[j]:g} m; "
                    f"every UAV must start inside the workspace), got {sides[key]!r}",
                    f"workspace.{key}",
                )
    return ws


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
        if not isinstance(raw, Mapping):
            raise ConfigurationError(f"must be a TOML document (a table), got {type_name(raw)}")
        _check_integers(raw, "")
        check_keys(raw, _SECTIONS, "", "section")
        name, description, duration, dt, seed = _parse_header(raw)
        model = _parse_model(raw)
        leader = _parse_leader(raw, duration, dt)
        uav_names, states = _parse_uavs(raw, model)
        formation = _parse_formation(raw, len(uav_names), duration)
        obstacles = _parse_obstacles(raw)
        mpc = _parse_mpc(raw)
        solver_name, solver_options = _parse_solver(raw)
        sec = table_at(raw, "faults", "", required=False)
        faults = FaultSettings.from_config(sec) if sec is not None else FaultSettings()
        workspace = _parse_workspace(raw, model, uav_names, states)
    except ConfigurationError as exc:
        path = one_line(exc.path) if exc.path else None
        raise ConfigurationError(one_line(exc.reason), path, source) from None
    return Scenario(
        name=name,
        description=description,
        duration=duration,
        dt=dt,
        seed=seed,
        model=model,
        leader=leader,
        uav_names=uav_names,
        initial_states=states,
        formation=formation,
        obstacles=obstacles,
        mpc=mpc,
        solver_name=solver_name,
        solver_options=solver_options,
        source=source,
        faults=faults,
        workspace=workspace,
    )


_SEGMENT_RE = re.compile(r"^([A-Za-z0-9_-]+)((?:\[\d+\])*)$")


def _parse_override(text: str) -> tuple[str, list[str | int], Any]:
    """``"a.b[2].c=value"`` -> (key as typed, tokens, TOML value)."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigurationError(
            f"override must look like KEY=VALUE (e.g. mpc.horizon_short=3), got {text!r}",
            None,
            _OVERRIDE_SOURCE,
        )
    key, _, value_text = text.partition("=")
    key = key.strip()
    tokens: list[str | int] = []
    for part in key.split("."):
        m = _SEGMENT_RE.match(part.strip())
        if not m:
            raise ConfigurationError(
                "bad override key: expected dotted names with optional [index], e.g. "
                "obstacles[2].radius_m",
                key or "(empty)",
                _OVERRIDE_SOURCE,
            )
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    value_text = value_text.strip()
    if not value_text:
        raise ConfigurationError("override has an empty value", key, _OVERRIDE_SOURCE)
    try:
        doc = tomllib.loads(f"v = {value_text}")
    except tomllib.TOMLDecodeError:
        doc = {}
    # a bare string (solver.name=ipopt), or text that is more than one TOML value
    value = doc["v"] if list(doc) == ["v"] else value_text
    return key, tokens, value


def _apply_override(raw: dict[str, Any], key: str, tokens: list[str | int], value: Any) -> None:
    """Set ``raw[tokens...] = value``, creating missing tables; arrays must already exist."""
    node: Any = raw
    walked = ""
    for j, tok in enumerate(tokens):
        last = j == len(tokens) - 1
        if isinstance(tok, int):
            if not isinstance(node, list):
                raise ConfigurationError(
                    f"bad override key: {walked} is not an array, cannot index it",
                    key,
                    _OVERRIDE_SOURCE,
                )
            if tok >= len(node):
                raise ConfigurationError(
                    f"bad override key: index {tok} is out of range ({walked} has "
                    f"{len(node)} entries)",
                    key,
                    _OVERRIDE_SOURCE,
                )
            walked = f"{walked}[{tok}]"
            if last:
                node[tok] = value
            else:
                node = node[tok]
            continue
        if not isinstance(node, dict):
            raise ConfigurationError(
                f"bad override key: {walked} is not a table, cannot set '{tok}' in it",
                key,
                _OVERRIDE_SOURCE,
            )
        walked = join(walked, tok)
        if last:
            node[tok] = value
        elif tok not in node:
            if isinstance(tokens[j + 1], int):
                raise ConfigurationError(
                    f"bad override key: there is no array {walked} to index",
                    key,
                    _OVERRIDE_SOURCE,
                )
            node[tok] = {}
            node = node[tok]
        else:
            node = node[tok]


def _blame_override(exc: ConfigurationError, keys: Sequence[str]) -> bool:
    """Is the error about an overridden key, inside one, or about a table an override made
    (``--set nosuch.key=1`` -> ``nosuch: unknown section``)?"""
    path = exc.path or ""
    return bool(path) and any(
        path == k or path.startswith((k + ".", k + "[")) or k.startswith((path + ".", path + "["))
        for k in keys
    )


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
    if isinstance(overrides, str):
        overrides = [overrides]
    keys = []
    for item in overrides:
        try:
            key, tokens, value = _parse_override(item)
            _apply_override(raw, key, tokens, value)
        except ConfigurationError as exc:
            path = one_line(exc.path) if exc.path else None
            raise ConfigurationError(one_line(exc.reason), path, exc.source) from None
        keys.append(key.replace(" ", ""))
    try:
        return scenario_from_dict(raw, source)
    except ConfigurationError as exc:
        if keys and _blame_override(exc, keys):
            raise ConfigurationError(exc.reason, exc.path, _OVERRIDE_SOURCE) from None
        raise


def _scenario_dir() -> Any:
    return importlib.resources.files("swarmpc.scenarios")


def shipped_scenarios() -> list[str]:
    """Names of the scenarios shipped in :mod:`swarmpc.scenarios`, sorted."""
    return sorted(
        p.name[: -len(".toml")]
        for p in _scenario_dir().iterdir()
        if p.name.endswith(".toml") and p.is_file()
    )


def shipped_scenario_text(name: str) -> str:
    """The TOML text of the shipped scenario ``name``, verbatim (comments included).

    Raises
    ------
    ConfigurationError
        If no scenario of that name is shipped (the message lists the shipped names).
    """
    names = shipped_scenarios()
    if name not in names:
        raise ConfigurationError(
            f"no shipped scenario named '{name}'{suggest(name, names)} "
            f"(allowed: {', '.join(names)}; or give a path to a .toml file)"
        )
    return (_scenario_dir() / f"{name}.toml").read_text(encoding="utf-8")


def _is_shipped_name(source: str) -> bool:
    seps = {"/", os.sep} | ({os.altsep} if os.altsep else set())
    return not any(s in source for s in seps) and not source.endswith(".toml")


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
    if isinstance(source, str) and _is_shipped_name(source):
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
        "psi_deg": _deg_out(float(x0[3])),
        "lambda_mps": float(x0[5]),
        "segments": [
            {
                "t_start_s": seg.t_start,
                "t_end_s": seg.t_end,
                "v_mps": seg.v,
                "yaw_rate_degps": _deg_out(seg.yaw_rate),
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
            "psi_deg": _deg_out(float(st[3])),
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
        "model": _clean_degree_keys(s.model.to_config()),
        "leader": leader_table,
        "uavs": uavs,
        "formation": formation,
        "obstacles": [_obstacle_table(o) for o in s.obstacles],
        "mpc": mpc,
        "solver": {"name": s.solver_name, "options": copy.deepcopy(s.solver_options)},
        **({"faults": s.faults.to_config()} if s.faults.active else {}),
        **({"workspace": s.workspace.to_config()} if s.workspace.bounded else {}),
    }


# --------------------------------------------------------------------------- TOML writer

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else _toml_scalar(key)


def _toml_scalar(value: Any) -> str:
    import tomli_w  # deferred: tomli_w (only writing TOML needs it)

    return tomli_w.dumps({"v": value})[len("v = ") :].rstrip("\n")


def _toml_inline(value: Any) -> str:
    """A value on one line: arrays and tables inline, scalars as tomli_w writes them."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_inline(v) for v in value) + "]"
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = ", ".join(f"{_toml_key(k)} = {_toml_inline(v)}" for k, v in value.items())
        return "{ " + items + " }"
    return _toml_scalar(value)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _emit(lines: list[str], header: str, table: Mapping[str, Any], array: bool = False) -> None:
    """Append ``table`` under ``[header]`` (``[[header]]`` when ``array``): scalars first."""
    plain = [(k, v) for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)]
    nested = [(k, v) for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)]
    if header and (array or plain or not nested):
        if lines:
            lines.append("")
        lines.append(f"[[{header}]]" if array else f"[{header}]")
    for k, v in plain:
        if isinstance(v, list) and v and all(isinstance(e, list) for e in v):
            rows = "".join(f"  {_toml_inline(e)},\n" for e in v)  # a matrix: one row a line
            lines.append(f"{_toml_key(k)} = [\n{rows}]")
        else:
            lines.append(f"{_toml_key(k)} = {_toml_inline(v)}")
    for k, v in nested:  # file order; only the plain keys must precede the sub-tables
        sub = join(header, _toml_key(k))
        if isinstance(v, dict):
            _emit(lines, sub, v)
        else:
            for item in v:
                _emit(lines, sub, item, array=True)


def dump_scenario(s: Scenario) -> str:
    """TOML text of a scenario; :func:`parse_scenario` reads it back to an equal scenario.

    Floats are written as floats and infinite heights as ``inf``; the text is stable
    (``dump(parse(dump(s))) == dump(s)``). Comments of the original file are not kept.
    """
    head = f"# swarmpc scenario '{s.name}' (written by swarmpc; units in the key names)"
    return table_to_toml(scenario_to_dict(s), head)


def table_to_toml(table: Mapping[str, Any], comment: str = "") -> str:
    """TOML text of a TOML-shaped table in the layout of the shipped scenarios (a section
    per table, ``[[uavs]]`` per entry, matrices one row a line), after the ``comment``
    lines (already ``#``-prefixed)."""
    lines = comment.splitlines()
    _emit(lines, "", table)
    return "\n".join(lines) + "\n"


def _source_label(source: str | None) -> str:
    if source is None:
        return "(in memory)"
    return f"{source} (shipped)" if _is_shipped_name(source) else source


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
        f"control {m.control_horizon}",
        f"formation  {phases}",
        f"leader     {len(s.leader.segments)} segments",
    ]
    if s.workspace.bounded:
        lines.append(f"workspace  {s.workspace.describe()}")
    return "\n".join(lines)

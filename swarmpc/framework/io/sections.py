"""The sections of a scenario file read into validated objects (the format is the module
docstring of :mod:`swarmpc.framework.io.scenario`), and the value helpers that write them back.

Each ``_parse_<section>`` checks its table completely (keys, types, ranges, the sanity bounds
below) and raises a :class:`~swarmpc.framework.core.errors.ConfigurationError` naming the key
path; :func:`read_sections` reads them all in dependency order (the model before the UAVs,
whose speeds it bounds; the UAVs before the formation and the workspace).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import typing
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import (
    check_keys,
    convert_typed,
    float_value,
    join,
    read_number,
    read_string,
    show,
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

__all__ = [
    "DEFAULT_MODEL",
    "DEFAULT_SOLVER",
    "clean_degree_keys",
    "deg_out",
    "obstacle_table",
    "read_sections",
]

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


# --------------------------------------------------------------------------- value helpers


def _round_deg(value: float) -> float:
    """Degrees written back from radians, rounded to 12 significant digits.

    ``radians`` then ``degrees`` is not always the identity in floating point; rounding makes
    ``load(dump(load(x)))`` equal ``load(x)`` exactly.
    """
    return float(f"{value:.12g}")


def deg_out(rad: float) -> float:
    """Degrees of ``rad``, rounded as :func:`_round_deg` rounds them."""
    return _round_deg(math.degrees(rad))


def clean_degree_keys(table: dict[str, Any]) -> dict[str, Any]:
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


def obstacle_table(o: Any) -> dict[str, Any]:
    """The ``[[obstacles]]`` table of an obstacle (``velocity_mps`` when it moves)."""
    table = clean_degree_keys(o.to_config())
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


def _mpc_fields() -> dict[str, Any]:
    hints = typing.get_type_hints(MPCSettings)
    return {f.name: hints[f.name] for f in dataclasses.fields(MPCSettings) if f.init}


def _parse_mpc(raw: Mapping[str, Any]) -> MPCSettings:
    sec = table_at(raw, "mpc", "", required=False) or {}
    fields = _mpc_fields()
    check_keys(sec, list(fields), "mpc", "key")
    kwargs = {key: convert_typed(value, fields[key], f"mpc.{key}") for key, value in sec.items()}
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


#: how far (m) a UAV's start may lie inside an obstacle (rounding of a start on a face), and
#: two starts closer than 2 R^p (two protection spheres that touch)
START_INSIDE_TOL_M = 1e-6


def _check_starts_outside(
    obstacles: Sequence[Any], model: Any, names: Sequence[str], states: np.ndarray
) -> None:
    """Every UAV starts outside every obstacle (at t = 0): a start on a face, as the paper's
    UAV1 and UAV6 on jungle area 1's top (Table 2, Table 6), is allowed; a start inside is
    a collision before the first control, which no controller can undo."""
    pos = states[:, list(model.position_indices)]
    for j, o in enumerate(obstacles):
        sd_at = getattr(o, "signed_distance_at", None)
        if sd_at is None:  # a plugin without the geometry helpers: nothing to check
            continue
        # an obstacle at an absurd but finite coordinate (1e154 m) is infinitely far: no
        # overflow warning from the squares of its distance
        with np.errstate(over="ignore", under="ignore"):
            sd = np.asarray(_plugin_call(sd_at, f"obstacles[{j}]", pos, 0.0), dtype=float)
        sd = sd.reshape(-1)
        i = int(np.argmin(sd))
        if sd[i] < -START_INSIDE_TOL_M:
            raise ConfigurationError(
                f"{names[i]} starts {-sd[i]:.3g} m inside obstacle '{o.name}' (obstacles[{j}]); "
                "every UAV must start outside every obstacle (signed distance >= 0)",
                f"uavs[{i}]",
            )


def _check_starts_apart(
    model: Any, names: Sequence[str], states: np.ndarray, protection_radius: float
) -> None:
    """Every pair of UAVs starts at least 2 R^p apart (eqs. 19-20): two protection spheres
    that overlap at t = 0 are a separation violation before the first control, which no
    controller can undo (the rule of a start inside an obstacle, for UAV pairs)."""
    pos = states[:, list(model.position_indices)]
    if len(pos) < 2:
        return
    need = 2.0 * float(protection_radius)
    gaps = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    gaps[np.tril_indices(len(pos))] = np.inf  # each pair once, i < j
    i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
    if gaps[i, j] < need - START_INSIDE_TOL_M:
        raise ConfigurationError(
            f"{names[j]} starts {gaps[i, j]:.3g} m from {names[i]} (uavs[{i}]), closer than "
            f"2 R^p = {need:g} m (mpc.protection_radius = {protection_radius:g} m): their "
            "protection zones overlap before the first control; start them at least 2 R^p "
            "apart or lower mpc.protection_radius",
            f"uavs[{j}]",
        )


def read_sections(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Every section of the TOML document ``raw`` validated, as the keyword arguments of
    :class:`~swarmpc.framework.io.scenario.Scenario` (all but ``source``).

    Raises
    ------
    ConfigurationError
        The first invalid or unknown entry, naming its key path (not the file).
    """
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
    _check_starts_outside(obstacles, model, uav_names, states)
    _check_starts_apart(model, uav_names, states, mpc.protection_radius)
    return {
        "name": name,
        "description": description,
        "duration": duration,
        "dt": dt,
        "seed": seed,
        "model": model,
        "leader": leader,
        "uav_names": uav_names,
        "initial_states": states,
        "formation": formation,
        "obstacles": obstacles,
        "mpc": mpc,
        "solver_name": solver_name,
        "solver_options": solver_options,
        "faults": faults,
        "workspace": workspace,
    }

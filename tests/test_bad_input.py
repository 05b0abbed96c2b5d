"""Bad scenario input: property-based mutations of the shipped paper scenario.

Every strategy takes the parsed ``paper.toml`` and makes one mutation that is invalid by
construction (wrong type, out of range, missing or unknown key, empty list, inconsistent
formation, NaN / inf, wrong nesting) together with the key paths an error may name. The
property: :func:`scenario_from_dict` raises a :class:`ConfigurationError` whose ``path`` is one
of them and whose message is one line ``t.toml: <path>: ...``; any other exception (KeyError,
TypeError, OverflowError, a numpy warning turned into an error, ...) fails the test. Mutations
that may be valid are checked against an independent oracle ("loads with that value, or a
ConfigurationError naming the key"). The CLI part writes mutated files for ``swarmpc check``
and passes bad ``--set`` values to ``swarmpc run``: exit code 2 and one line on stderr.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import string
import sys
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmpc.cli import main
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.scenario import scenario_from_dict, shipped_scenario_text

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: deterministic in CI: the same examples on every run, no example database
PROPERTY = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)

BASE: dict[str, Any] = tomllib.loads(shipped_scenario_text("paper"))
N_UAV = len(BASE["uavs"])
ARRAYS_OF_TABLES = {("uavs",), ("formation",), ("obstacles",), ("leader", "segments")}
INT_FIELDS = {("scenario", "seed"), *(("mpc", k) for k in ("horizon_long", "horizon_short"))}
INT_FIELDS.add(("mpc", "control_horizon"))
CYLINDERS = [i for i, o in enumerate(BASE["obstacles"]) if o["kind"] == "cylinder"]
SOURCE = "t.toml"

Path = tuple[str | int, ...]


# --- paths into the parsed document ----------------------------------------------------------


def fmt(path: Path) -> str:
    """``("obstacles", 2, "radius_m")`` -> ``"obstacles[2].radius_m"``."""
    out = ""
    for tok in path:
        out = f"{out}[{tok}]" if isinstance(tok, int) else (f"{out}.{tok}" if out else tok)
    return out


def walk(node: Any, path: Path = ()) -> list[tuple[Path, Any]]:
    """Every (path, value) below ``node`` (tables, arrays and scalars), depth first."""
    out: list[tuple[Path, Any]] = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        out.append(((*path, key), value))
        if isinstance(value, (dict, list)):
            out.extend(walk(value, (*path, key)))
    return out


def kind_of(path: Path, value: Any) -> str:
    if path in ARRAYS_OF_TABLES:
        return "tables"
    if isinstance(value, bool):
        return "bool"
    if path in INT_FIELDS:
        return "int"
    if isinstance(value, (int, float)):
        return "number"
    return {str: "str", list: "array", dict: "table"}[type(value)]


NODES = [(p, v, kind_of(p, v)) for p, v in walk(BASE)]
NUMBER_LEAVES = [p for p, _, k in NODES if k == "number"]
TABLE_PATHS = [()] + [p for p, v, _ in NODES if isinstance(v, dict) and p != ("solver", "options")]


def parent_array(path: Path) -> set[str]:
    """The array's path when ``path`` is an element of an array of tables (``[[uavs]]``): the
    array is what the error names when an element is not a table."""
    return {fmt(path[:-1])} if path and path[:-1] in ARRAYS_OF_TABLES else set()


@dataclasses.dataclass
class Mutation:
    """A mutated document, what was done, and the key paths a correct error may name."""

    raw: dict[str, Any]
    what: str
    expected: set[str]


def mutate(path: Path, value: Any, expected: set[str] | None = None, raw=None) -> Mutation:
    """``raw`` (default: a copy of the paper) with ``raw[path] = value`` (DELETE removes it)."""
    raw = copy.deepcopy(BASE) if raw is None else raw
    node = raw
    for tok in path[:-1]:
        node = node[tok]
    if value is DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    shown = "deleted" if value is DELETE else f"= {value!r}"
    return Mutation(
        raw, f"{fmt(path)} {shown}"[:200], {fmt(path)} if expected is None else expected
    )


DELETE: Any = object()


def assert_rejected(m: Mutation) -> ConfigurationError:
    """``scenario_from_dict`` raises a one-line ConfigurationError naming an expected path."""
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        with pytest.raises(ConfigurationError) as info:
            scenario_from_dict(m.raw, SOURCE)
    exc = info.value
    msg = str(exc)
    assert exc.path in m.expected, f"{m.what}: expected one of {sorted(m.expected)}, got {msg}"
    assert msg.startswith(f"{SOURCE}: {exc.path}: " if exc.path else f"{SOURCE}: ") and exc.reason
    assert len(msg.splitlines()) == 1 and msg.isprintable(), msg
    return exc


def load(raw: dict[str, Any]):
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        return scenario_from_dict(raw, SOURCE)


# --- value strategies --------------------------------------------------------------------------

FLOATS = st.floats(allow_nan=True, allow_infinity=True)
INT64 = st.integers(-(2**63), 2**63 - 1)
NUMBERS = INT64 | FLOATS
TEXT = st.text(max_size=8)
TABLES = st.dictionaries(st.text(string.ascii_letters, min_size=1, max_size=4), INT64, max_size=2)
LISTS = st.lists(INT64 | st.floats(allow_nan=False), max_size=3)
SCALARS = NUMBERS | TEXT | st.booleans()
#: values of a wrong TOML type for each kind of node of the paper scenario
WRONG = {
    "number": TEXT | st.booleans() | LISTS | TABLES | st.datetimes(),
    "int": FLOATS | TEXT | st.booleans() | LISTS | TABLES,
    "str": NUMBERS | st.booleans() | LISTS | TABLES,
    "bool": NUMBERS | TEXT | LISTS | TABLES,
    "array": NUMBERS | TEXT | st.booleans() | TABLES,
    "table": NUMBERS | TEXT | st.booleans() | st.lists(INT64, min_size=1, max_size=3),
    "tables": NUMBERS | TEXT | TABLES | st.lists(NUMBERS | TEXT, min_size=1, max_size=3),
}


def finite(lo: float | None = None, hi: float | None = None, **kw) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, **kw)


def negative() -> st.SearchStrategy[float]:
    return finite(hi=0.0, exclude_max=True) | st.integers(max_value=-1)


def non_positive() -> st.SearchStrategy[float]:
    return finite(hi=0.0) | st.integers(-(2**63), 0)


# --- mutation strategies ----------------------------------------------------------------------


@st.composite
def wrong_type(draw) -> Mutation:
    path, _, kind = draw(st.sampled_from(NODES))
    return mutate(path, draw(WRONG[kind]), {fmt(path)} | parent_array(path))


@st.composite
def not_representable(draw) -> Mutation:
    """NaN and infinities where a finite number is required, integers beyond 64 bits."""
    if draw(st.booleans()):
        path = draw(st.sampled_from([p for p, _, _ in NODES]))
        big = draw(st.integers(min_value=2**63) | st.integers(max_value=-(2**63) - 1))
        return mutate(path, big, {fmt(path)} | parent_array(path))
    path = draw(st.sampled_from(NUMBER_LEAVES))
    bad = [math.nan, -math.inf] + ([] if path[-1] == "height_m" else [math.inf])
    return mutate(path, draw(st.sampled_from(bad)))


def required_paths() -> list[Path]:
    out: list[Path] = [("scenario",), ("leader",), ("uavs",), ("formation",)]
    out += [("scenario", k) for k in ("name", "duration_s", "dt_s")]
    out += [("model", "kind"), ("solver", "name")]
    out += [("leader", k) for k in ("x_m", "y_m", "z_m", "v_mps", "psi_deg", "segments")]
    for i in range(len(BASE["leader"]["segments"])):
        out += [("leader", "segments", i, k) for k in ("t_start_s", "t_end_s", "v_mps")]
    for i in range(N_UAV):
        out += [("uavs", i, k) for k in ("x_m", "y_m", "z_m", "v_mps", "psi_deg")]
    for i in range(len(BASE["formation"])):
        out += [("formation", i, k) for k in ("t_start_s", "t_end_s", "shape", "offsets_m")]
    for i, o in enumerate(BASE["obstacles"]):
        extra = {"cylinder": ("height_m",), "sphere": ("z_m",)}.get(o["kind"], ())  # hemisphere:
        keys = ("kind", "x_m", "y_m", "radius_m", *extra)  # z_m defaults to 0 (its base plane)
        out += [("obstacles", i, k) for k in keys]
    return out


REQUIRED = required_paths()
OPTIONAL = [p for p, _, _ in NODES if isinstance(p[-1], str) and p not in REQUIRED]


@st.composite
def unknown_key(draw) -> Mutation:
    table = draw(st.sampled_from(TABLE_PATHS))
    key = "unknown_" + draw(st.text(string.ascii_lowercase + string.digits + "_-", max_size=8))
    return mutate((*table, key), draw(SCALARS))


def _pick(draw, paths: list[Path]) -> Path:
    return draw(st.sampled_from(paths))


@st.composite
def out_of_range(draw) -> Mutation:
    """A value of the right type outside its documented range (or a cross-field rule)."""
    case = draw(st.integers(0, 17))
    if case == 0:
        path = ("obstacles", draw(st.integers(0, len(BASE["obstacles"]) - 1)), "radius_m")
        return mutate(path, draw(non_positive()))
    if case == 1:
        return mutate(
            ("obstacles", draw(st.sampled_from(CYLINDERS)), "height_m"), draw(non_positive())
        )
    if case == 2:
        key = draw(st.sampled_from(["dt_s", "duration_s"]))
        return mutate(("scenario", key), draw(non_positive()))
    if case == 3:  # duration not a multiple of dt; dt beyond its sanity bound
        if draw(st.booleans()):
            return mutate(("scenario", "duration_s"), 100.0 + draw(finite(0.01, 0.49)))
        return mutate(("scenario", "dt_s"), draw(finite(3600.0, exclude_min=True)))
    if case == 4:
        keys = ["beta_v_s", "beta_psi_s", "beta_z_s", "beta_lambda_s", "dv_max_mps2"]
        keys += ["dpsi_max_degps", "dlambda_max_mps2"]
        return mutate(("model", draw(st.sampled_from(keys))), draw(non_positive()))
    if case == 5:  # lower bound >= upper bound
        lo, hi, value_lo, value_hi = draw(
            st.sampled_from(
                [("v_min", "v_max", 5.0, 15.0), ("lambda_min", "lambda_max", -5.0, 5.0)]
                + [("psi_min", "psi_max", 0.0, 360.0)]
            )
        )
        unit = "_deg" if lo.startswith("psi") else "_mps"
        pair = {f"model.{lo}{unit}", f"model.{hi}{unit}"}
        if draw(st.booleans()):
            return mutate(("model", lo + unit), draw(finite(value_hi, 1e6)), pair)
        return mutate(("model", hi + unit), draw(finite(-1e6, value_lo)), pair)
    if case == 6:  # a UAV outside the model's speed bounds
        i = draw(st.integers(0, N_UAV - 1))
        if draw(st.booleans()):
            v = draw(finite(hi=5.0, exclude_max=True) | finite(lo=15.0, exclude_min=True))
            return mutate(("uavs", i, "v_mps"), v)
        lam = draw(finite(hi=-5.0, exclude_max=True) | finite(lo=5.0, exclude_min=True))
        return mutate(("uavs", i, "lambda_mps"), lam)
    if case == 7:  # the leader's speed and climb rate must be its first segment's
        if draw(st.booleans()):
            v = draw(finite(0.0, 1e4).filter(lambda x: abs(x - 10.0) > 1e-6))
            return mutate(("leader", "v_mps"), v)
        lam = draw(finite(-1e4, 1e4).filter(lambda x: abs(x) > 1e-6))
        return mutate(("leader", "lambda_mps"), lam)
    if case == 8:
        i = draw(st.integers(0, len(BASE["leader"]["segments"]) - 1))
        return mutate(("leader", "segments", i, "v_mps"), draw(negative()))
    if case == 9:  # coordinates beyond the sanity bound of 1e7 m
        big = draw(finite(lo=1e7, exclude_min=True)) * draw(st.sampled_from([1.0, -1.0]))
        spot = draw(st.sampled_from(["leader", "uav", "offset"]))
        if spot == "leader":
            return mutate(("leader", draw(st.sampled_from(["x_m", "y_m", "z_m"]))), big)
        if spot == "uav":
            i = draw(st.integers(0, N_UAV - 1))
            return mutate(("uavs", i, draw(st.sampled_from(["x_m", "y_m", "z_m"]))), big)
        path = ("formation", draw(st.integers(0, 1)), "offsets_m")
        return mutate((*path, draw(st.integers(0, N_UAV - 1)), draw(st.integers(0, 2))), big)
    if case == 10:  # prediction horizons: at least 2, at most 1000
        key = draw(st.sampled_from(["horizon_long", "horizon_short"]))
        h = draw(st.integers(-(2**63), 1) | st.integers(1001, 2**63 - 1))
        return mutate(("mpc", key), h)
    if case == 11:  # control horizon: >= 1 and <= both prediction horizons (6 and 4)
        n = draw(st.integers(-(2**63), 0) | st.integers(5, 2**63 - 1))
        return mutate(("mpc", "control_horizon"), n)
    if case == 12:  # negative weights
        if draw(st.booleans()):
            keys = ["q_z", "q_z_terminal", "r_z", "r_obs_xy", "r_obs_z", "r_uav_xy", "r_uav_z"]
            return mutate(("mpc", draw(st.sampled_from(keys))), draw(negative()))
        key = draw(st.sampled_from(["q_xy", "q_xy_terminal", "r_xy"]))
        j = draw(st.integers(0, len(BASE["mpc"][key]) - 1))
        return mutate(("mpc", key, j), draw(negative()), {f"mpc.{key}", f"mpc.{key}[{j}]"})
    if case == 13:  # weight vectors of the wrong length
        key = draw(st.sampled_from(["q_xy", "q_xy_terminal", "r_xy"]))
        n = len(BASE["mpc"][key])
        rows = draw(st.lists(finite(0.0, 10.0), max_size=6).filter(lambda r: len(r) != n))
        return mutate(("mpc", key), rows)
    if case == 14:  # positive quantities of the MPC
        keys = ["delta_h", "delta_lambda_max", "protection_radius", "detection_distance"]
        keys += ["barrier_epsilon", "cylinder_weight_min_altitude", "feasibility_tolerance"]
        keys += ["uav_activation_distance"]
        return mutate(("mpc", draw(st.sampled_from(keys))), draw(non_positive()))
    if case == 15:  # d^d > R^p
        pair = {"mpc.detection_distance", "mpc.protection_radius"}
        if draw(st.booleans()):
            return mutate(("mpc", "protection_radius"), draw(finite(105.0, 1e6)), pair)
        return mutate(("mpc", "detection_distance"), draw(finite(1e-9, 2.0)), pair)
    if case == 16:  # a choice outside its allowed names, an unknown plugin name
        path = draw(
            st.sampled_from(
                [("mpc", k) for k in ("decoupling", "delta_h_sign", "detection_rule")]
                + [("mpc", "intrusion_rule"), ("model", "kind"), ("solver", "name")]
                + [("obstacles", i, "kind") for i in range(len(BASE["obstacles"]))]
            )
        )
        return mutate(path, "no such " + draw(TEXT))
    # negative seed, blank names, duplicate names
    spot = draw(st.sampled_from(["seed", "blank", "uav", "obstacle"]))
    if spot == "seed":
        return mutate(("scenario", "seed"), draw(st.integers(-(2**63), -1)))
    if spot == "blank":
        path = draw(st.sampled_from([("scenario", "name"), ("formation", 0, "shape")]))
        return mutate(path, draw(st.text(" \t", max_size=3)))
    what = "uavs" if spot == "uav" else "obstacles"
    i, j = sorted(
        draw(st.lists(st.integers(0, len(BASE[what]) - 1), min_size=2, max_size=2, unique=True))
    )
    return mutate((what, j, "name"), BASE[what][i]["name"])


def _schedule(draw, name: Path, n: int, horizon: float) -> Mutation:
    """A broken time schedule (formation phases, leader segments): gap, overlap, reversed
    window, wrong start, short cover, reordered or empty."""
    t_end = [float(row["t_end_s"]) for row in _get(BASE, name)]
    case = draw(st.integers(0, 5))
    i = draw(st.integers(0, n - 1))
    if case == 0 and n > 1:  # gap or overlap at a boundary: the later start moves
        i = draw(st.integers(1, n - 1))
        shift = draw(finite(-100.0, t_end[i] - t_end[i - 1] - 1e-3).filter(lambda d: abs(d) > 1e-6))
        return mutate((*name, i, "t_start_s"), t_end[i - 1] + shift)
    if case == 1 and n > 1:  # the earlier end moves: a gap / overlap, or a reversed window
        i = draw(st.integers(0, n - 2))
        end = t_end[i] + draw(finite(-100.0, 100.0).filter(lambda d: abs(d) > 1e-6))
        return mutate(
            (*name, i, "t_end_s"),
            end,
            {fmt((*name, i, "t_end_s")), fmt((*name, i + 1, "t_start_s"))},
        )
    if case == 2:  # an empty or reversed window
        start = _get(BASE, (*name, i, "t_start_s"))
        return mutate((*name, i, "t_end_s"), start - draw(finite(0.0, 1e3)))
    if case == 3:  # the first window does not start at 0
        first_end = t_end[0]
        start = draw(finite(-1e3, first_end - 1e-3).filter(lambda t: abs(t) > 1e-6))
        return mutate((*name, 0, "t_start_s"), start)
    if case == 4:  # the last window ends before the run does
        start = _get(BASE, (*name, n - 1, "t_start_s"))
        return mutate((*name, n - 1, "t_end_s"), draw(finite(start + 1e-3, horizon - 1e-3)))
    if n > 1 and draw(st.booleans()):  # reordered
        rows = list(_get(BASE, name))
        order = draw(st.permutations(range(n)).filter(lambda p: p[0] != 0))
        return mutate(name, [copy.deepcopy(rows[k]) for k in order], {fmt((*name, 0, "t_start_s"))})
    return mutate(name, [])  # empty


def _get(raw: Any, path: Path) -> Any:
    for tok in path:
        raw = raw[tok]
    return raw


@st.composite
def inconsistent_schedule(draw) -> Mutation:
    """Formations and leader segments that do not fit the UAVs or do not cover the run."""
    case = draw(st.integers(0, 4))
    duration = BASE["scenario"]["duration_s"]
    if case == 0:
        return _schedule(draw, ("formation",), len(BASE["formation"]), duration)
    if case == 1:
        name = ("leader", "segments")
        return _schedule(draw, name, len(BASE["leader"]["segments"]), duration)
    p = draw(st.integers(0, len(BASE["formation"]) - 1))
    offsets = ("formation", p, "offsets_m")
    row = st.lists(finite(-50.0, 50.0), min_size=3, max_size=3)
    if case == 2:  # offset count != UAV count
        rows = draw(st.lists(row, max_size=12).filter(lambda r: len(r) != N_UAV))
        return mutate(offsets, rows)
    if case == 3:  # a row that is not [x, y, z]
        j = draw(st.integers(0, N_UAV - 1))
        bad = draw(st.lists(finite(-50.0, 50.0), max_size=6).filter(lambda r: len(r) != 3))
        return mutate((*offsets, j), bad)
    # a UAV removed or added: every phase now has the wrong number of offsets
    raw = copy.deepcopy(BASE)
    if draw(st.booleans()):
        del raw["uavs"][draw(st.integers(0, N_UAV - 1))]
        what = "a UAV removed"
    else:
        extra = copy.deepcopy(raw["uavs"][draw(st.integers(0, N_UAV - 1))])
        extra["name"] = "extra UAV"
        raw["uavs"].insert(draw(st.integers(0, N_UAV)), extra)
        what = "a UAV added"
    if draw(st.booleans()):
        raw["uavs"] = []
        return Mutation(raw, "no UAVs", {"uavs"})
    return Mutation(raw, what, {"formation[0].offsets_m"})


@st.composite
def wrong_nesting(draw) -> Mutation:
    case = draw(st.integers(0, 3))
    if case == 0:  # a table inside an array
        path = draw(
            st.sampled_from([p for p in TABLE_PATHS if p and p[:-1] not in ARRAYS_OF_TABLES])
        )
        return mutate(path, [copy.deepcopy(_get(BASE, path))])
    arrays = sorted(ARRAYS_OF_TABLES)
    path = draw(st.sampled_from(arrays))
    if case == 1:  # an array of tables given as one table
        return mutate(path, copy.deepcopy(_get(BASE, path)[0]))
    if case == 2:  # an array of tables nested one level deeper
        return mutate(path, [copy.deepcopy(_get(BASE, path))])
    # a required key moved one table up: into the parent table, or out of an element of an
    # array of tables into the table that holds the array
    leaf = draw(st.sampled_from([p for p in REQUIRED if len(p) >= 2]))
    raw = copy.deepcopy(BASE)
    value = _get(raw, leaf)
    del _get(raw, leaf[:-1])[leaf[-1]]
    container = leaf[:-1]
    parent = container[:-2] if isinstance(container[-1], int) else container[:-1]
    _get(raw, parent)[leaf[-1]] = value
    return Mutation(raw, f"{fmt(leaf)} moved up", {fmt((*parent, leaf[-1])), fmt(leaf)})


# --- properties ---------------------------------------------------------------------------------


@PROPERTY
@given(wrong_type())
def test_wrong_type_names_the_key(m):
    assert_rejected(m)


@PROPERTY
@given(not_representable())
def test_nan_inf_and_huge_integers_name_the_key(m):
    assert_rejected(m)


def test_missing_required_key_names_it():
    """Every required key of the paper scenario, deleted one at a time."""
    assert len(REQUIRED) > 100
    for path in REQUIRED:
        exc = assert_rejected(mutate(path, DELETE))
        assert "missing" in exc.reason


def test_missing_optional_key_takes_its_default():
    """Every other key (and the optional sections), deleted one at a time: still valid."""
    assert ("mpc",) in OPTIONAL and ("uavs", 0, "name") in OPTIONAL
    for path in OPTIONAL:
        sc = load(mutate(path, DELETE).raw)
        if path[0] == "mpc" and len(path) == 2:
            assert getattr(sc.mpc, path[1]) == getattr(MPCSettings(), path[1])


@PROPERTY
@given(unknown_key())
def test_unknown_key_names_it(m):
    exc = assert_rejected(m)
    assert "unknown" in exc.reason and "allowed" in exc.reason


@PROPERTY
@given(
    st.sampled_from([(), ("mpc",), ("uavs", 0), ("obstacles", 1), ("model",)]),
    st.text(min_size=1, max_size=6),
)
def test_unknown_key_with_odd_characters_is_one_printable_line(table, text):
    """Keys may hold any character (quoted TOML keys): the error stays one line."""
    key = "~" + text
    m = mutate((*table, key), 1.0)
    with pytest.raises(ConfigurationError) as info:
        load(m.raw)
    msg = str(info.value)
    assert len(msg.splitlines()) == 1 and msg.isprintable(), msg
    assert msg.startswith(f"{SOURCE}: {fmt((*table, ''))}" if table else f"{SOURCE}: ~")
    assert "unknown" in info.value.reason


@PROPERTY
@given(out_of_range())
def test_out_of_range_value_names_the_key(m):
    assert_rejected(m)


@PROPERTY
@given(inconsistent_schedule())
def test_inconsistent_formation_or_schedule_names_the_key(m):
    assert_rejected(m)


@PROPERTY
@given(wrong_nesting())
def test_wrong_nesting_names_the_key(m):
    assert_rejected(m)


def test_empty_lists():
    """No UAVs, no formation phase, no leader segment: errors; no obstacles: valid."""
    for path in (("uavs",), ("formation",), ("leader", "segments")):
        exc = assert_rejected(mutate(path, []))
        assert "at least one" in exc.reason
    assert load(mutate(("obstacles",), []).raw).obstacles == ()


def test_non_string_keys_from_python_dicts():
    for table in ((), ("mpc",), ("uavs", 0)):
        m = mutate((*table, 7), 1.0, {fmt(table)} if table else {None})
        assert "must be strings" in assert_rejected(m).reason


# --- an independent oracle: "loads with that value, or an error naming the key" ------------


def _is_number(v: Any) -> bool:
    """A TOML number: a float, or an integer of the 64-bit range (not a boolean)."""
    if isinstance(v, bool):
        return False
    return isinstance(v, float) or (isinstance(v, int) and -(2**63) <= v < 2**63)


def _fin(v: Any) -> bool:
    return _is_number(v) and math.isfinite(v)


@dataclasses.dataclass(frozen=True)
class Field:
    """A scenario key, its validity rule (None: valid, else the paths an error may name) and
    how to read the loaded value back."""

    path: Path
    rule: Callable[[Any], set[str] | None]
    read: Callable[[Any], float]


def _rule(ok: Callable[[Any], bool]) -> Callable[[Any], set[str] | None]:
    return lambda v: None if ok(v) else set()


def _horizon_long(v: Any) -> set[str] | None:
    if isinstance(v, int) and not isinstance(v, bool) and 3 <= v <= 1000:
        return None
    if v == 2 and type(v) is int:  # valid on its own, shorter than control_horizon = 3
        return {"mpc.control_horizon"}
    return set()


def _duration(v: Any) -> set[str] | None:
    """dt = 0.5 s; the leader segments and the formation cover [0, 100] s."""
    if not (_fin(v) and v > 0):
        return set()
    if v / 0.5 > 1e6 + 0.5:  # more samples than the sanity bound allows
        return {"scenario.duration_s", "scenario.dt_s"}
    n = round(v / 0.5)
    if n < 1 or abs(n * 0.5 - v) > 1e-9 * max(1.0, v):
        return set()
    return {"leader.segments[7].t_end_s"} if v > 100.0 else None


FIELDS = [
    Field(("scenario", "duration_s"), _duration, lambda s: s.duration),
    Field(
        ("obstacles", 2, "radius_m"),
        _rule(lambda v: _fin(v) and v > 0),
        lambda s: s.obstacles[2].radius,
    ),
    Field(  # jungle area 2: no UAV starts over it (UAV1 and UAV6 stand on jungle area 1)
        ("obstacles", 1, "height_m"),
        _rule(lambda v: _is_number(v) and v > 0 and not math.isnan(v)),
        lambda s: s.obstacles[1].height,
    ),
    Field(("obstacles", 7, "x_m"), _rule(_fin), lambda s: s.obstacles[7].x),
    Field(
        ("uavs", 3, "v_mps"),
        _rule(lambda v: _fin(v) and 5 <= v <= 15),
        lambda s: s.initial_states[3, 2],
    ),
    Field(
        ("uavs", 1, "x_m"),
        _rule(lambda v: _fin(v) and abs(v) <= 1e7),
        lambda s: s.initial_states[1, 0],
    ),
    Field(("uavs", 5, "psi_deg"), _rule(_fin), lambda s: math.degrees(s.initial_states[5, 3])),
    Field(("mpc", "q_z"), _rule(lambda v: _fin(v) and v >= 0), lambda s: s.mpc.q_z),
    Field(("mpc", "delta_h"), _rule(lambda v: _fin(v) and v > 0), lambda s: s.mpc.delta_h),
    Field(("mpc", "horizon_long"), _horizon_long, lambda s: s.mpc.horizon_long),
    Field(
        ("scenario", "seed"),
        _rule(lambda v: type(v) is int and 0 <= v < 2**63),
        lambda s: s.seed,
    ),
    Field(("model", "beta_v_s"), _rule(lambda v: _fin(v) and v > 0), lambda s: s.model.beta_v),
]

ANY_VALUE = (
    NUMBERS
    | st.integers(-2000, 2000)
    | finite(-200.0, 200.0)
    | TEXT
    | st.booleans()
    | LISTS
    | TABLES
    | st.integers(2**63, 2**70)
    | st.integers(-10, 400).map(lambda k: 0.5 * k)
)


#: the two start checks of the scenario (a start inside an obstacle, two starts within 2 R^p)
START_CHECKS = re.compile(
    r"starts [^ ]+ m inside obstacle |starts [^ ]+ m from .*closer than 2 R\^p"
)


@PROPERTY
@given(st.sampled_from(FIELDS), ANY_VALUE)
def test_any_value_loads_or_names_the_key(field, value):
    m = mutate(field.path, value)
    expected = field.rule(value)
    if expected is None:
        try:
            got = field.read(load(m.raw))
        except ConfigurationError as exc:
            # a valid value can still move a start into an obstacle or within 2 R^p of
            # another UAV (a grown storm cell, a moved UAV): the start checks refuse it,
            # naming the UAV (tests/test_start_clear.py)
            assert exc.path.startswith("uavs[") and START_CHECKS.search(str(exc)), str(exc)
            return
        assert got == pytest.approx(float(value), rel=1e-12, abs=1e-12)
    else:
        m.expected = expected or {fmt(field.path)}
        assert_rejected(m)


# --- the command line -------------------------------------------------------------------------


def _file_cases() -> list[Mutation]:
    return [
        mutate(("uavs", 3, "v_mps"), "fast"),
        mutate(("mpc", "horizon_long"), 0),
        mutate(("formation", 1, "offsets_m"), BASE["formation"][1]["offsets_m"][:5]),
        mutate(("leader", "segments", 3, "t_start_s"), 51.0),
        mutate(("obstacles", 7, "colour"), "red"),
        mutate(("uavs", 0, "z_m"), math.nan),
        mutate(("scenario", "dt_s"), DELETE),
        mutate(("mpc", "bad\nkey"), 1),
        mutate(("model", "v_min_mps"), 20.0, {"model.v_min_mps"}),
    ]


@pytest.mark.parametrize("m", _file_cases(), ids=lambda m: m.what.split(" ")[0])
def test_cli_check_bad_file_exit_2_one_line(m, tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text(tomli_w.dumps(m.raw), encoding="utf-8")
    assert main(["check", str(f)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.endswith("\n")
    assert err.startswith(f"swarmpc: error: {f}: ")
    key = next(iter(m.expected)).replace("\n", " ")
    assert key in err


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("mpc.horizon_long=-1", "--set: mpc.horizon_long:"),
        ("nosuch.key=1", "--set: nosuch: unknown section"),
        ("model.v_max_mps=abc", "--set: model.v_max_mps:"),
        ("mpc.horizon_short=5000", "--set: mpc.horizon_short: must be at most 1000"),
        ("scenario.dt_s=1e-9", "--set: scenario.dt_s:"),
        ("uavs[0].x_m=nan", "--set: uavs[0].x_m:"),
        ("obstacles[9].radius_m=5", "--set: obstacles[9].radius_m: bad override key"),
        ("mpc.q_z", "KEY=VALUE"),
        ("mpc.q_z=99999999999999999999", "--set: mpc.q_z: integer outside the 64-bit range"),
    ],
)
def test_cli_run_bad_set_exit_2_one_line(override, named, tmp_path, capsys):
    out_dir = tmp_path / "out"
    argv = ["run", "--set", override, "--out", str(out_dir), "--quiet", "--no-figures"]
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and named in err, err
    assert not out_dir.exists()  # nothing ran, nothing was written

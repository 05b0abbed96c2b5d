"""The schema vocabulary (swarmpc.framework.core.schema): the messages a user reads for a bad
value, the same from every reader (scenario files, obstacle / model / solver options, the
generators, the CLI)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmpc.cli import main
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import (
    check_choice,
    check_flag,
    check_integer,
    check_keys,
    check_number,
    suggest,
    unknown,
)
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.solvers.pio_family import APCMPIO


def _message(fn, *args, **kwargs) -> str:
    with pytest.raises(ConfigurationError) as info:
        fn(*args, **kwargs)
    return str(info.value)


@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        ("ten", {}, "x: must be a finite number, got 'ten'"),
        (True, {}, "x: must be a finite number, got True"),
        (math.nan, {}, "x: must be a finite number, got nan"),
        (math.inf, {}, "x: must be a finite number, got inf"),
        (-math.inf, {"allow_inf": True}, "x: must be a number, got -inf"),
        (-1.0, {"lo": 0.0}, "x: must be a finite number >= 0, got -1.0"),
        (0.0, {"lo": 0.0, "strict_lo": True}, "x: must be a finite number > 0, got 0.0"),
        (1.5, {"lo": 0.0, "hi": 1.0}, "x: must be a finite number in [0, 1], got 1.5"),
        (3.0, {"hi": 2.0}, "x: must be a finite number <= 2, got 3.0"),
        (-1, {"lo": 0.0, "allow_inf": True, "why": "inf: no cap"},
         "x: must be a number >= 0 (inf: no cap), got -1"),
    ],
)  # fmt: skip
def test_check_number_says_what_is_allowed_and_what_was_given(value, kwargs, message):
    assert _message(check_number, value, "x", **kwargs) == message


def test_check_number_accepts_and_converts():
    assert check_number(np.float32(0.5), "x", lo=0.0, hi=1.0) == 0.5
    assert check_number(3, "x") == 3.0 and isinstance(check_number(3, "x"), float)
    assert check_number(math.inf, "x", allow_inf=True) == math.inf


def test_check_integer_choice_and_flag():
    assert _message(check_integer, 2.5, "n", 0) == "n: must be an integer >= 0, got 2.5"
    assert _message(check_integer, True, "n", 0) == "n: must be an integer >= 0, got True"
    assert _message(check_integer, 65, "n", 0, 64, why="sub-steps") == (
        "n: must be an integer in [0, 64] (sub-steps), got 65"
    )
    assert check_integer(np.int64(3), "n", 1) == 3
    assert _message(check_choice, "zxy", "order", ("xy_z", "z_xy")) == (
        "order: must be one of 'xy_z', 'z_xy', got 'zxy'; did you mean 'z_xy'?"
    )
    assert _message(check_choice, 1, "flag", (True, False)) == (
        "flag: must be one of True, False, got 1"
    )
    assert _message(check_flag, 1, "polish") == "polish: must be true or false, got 1 (an integer)"
    assert check_flag(np.bool_(True), "polish") is True


def test_unknown_keys_list_the_allowed_ones_sorted_and_suggest_the_closest():
    msg = _message(check_keys, {"radius": 1.0}, {"x_m", "radius_m", "kind"}, "obstacles[2]")
    assert msg == (
        "obstacles[2].radius: unknown key (allowed: kind, radius_m, x_m); did you mean 'radius_m'?"
    )
    # a list keeps its order; nothing close: no hint
    msg = _message(check_keys, {"zzz": 1}, ["b", "a"], "t", "section")
    assert msg == "t.zzz: unknown section (allowed: b, a)"
    assert (
        _message(check_keys, {1: 2}, ["a"], "t")
        == "t: key names must be strings, got 1 (an integer)"
    )
    assert suggest("APCMPIO", ["apcmpio", "pso"], ignore_case=True) == "; did you mean 'apcmpio'?"
    assert suggest("APCMPIO", ["apcmpio", "pso"]) == ""
    assert unknown("family", ["forest", "walls"], "forst", named=True) == (
        "unknown family 'forst' (allowed: forest, walls); did you mean 'forest'?"
    )
    assert unknown("parameter", ["tree_gap_m"], "tree_gap", listed=False) == (
        "unknown parameter; did you mean 'tree_gap_m'?"
    )


def test_settings_and_solver_options_read_the_same():
    with pytest.raises(ConfigurationError, match=r"^mpc\.semi_order: must be one of 'xy_z', "):
        MPCSettings(semi_order="zxy")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"did you mean 'z_xy'\?$"):
        MPCSettings(semi_order="zxy")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"^mpc\.clearance_substeps: must be an integer"):
        MPCSettings(clearance_substeps=65)
    with pytest.raises(ConfigurationError) as info:
        APCMPIO(mutation="adaptiv")
    assert str(info.value) == (
        "solver.options.mutation: must be one of 'none', 'stagnation', 'adaptive', got "
        "'adaptiv'; did you mean 'adaptive'?"
    )
    with pytest.raises(
        ConfigurationError, match=r"^solver\.options\.population_floor: must be an "
    ):
        APCMPIO(population=10, population_floor=11)


def test_the_cli_prints_the_vocabulary_message_in_one_line(capsys):
    assert main(["run", "--set", "mpc.semi_order=zxy", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "did you mean 'z_xy'?" in err


def test_the_scenarios_solver_options_are_not_dropped_silently_for_another_solver(caplog):
    """``swarmpc run --solver pso`` on a scenario whose [solver] is apcmpio with options: the
    options are APCMPIO's and PSO runs with its defaults, and the log says so and how to give
    PSO options; the scenario's own solver takes them without a word."""
    import logging

    from swarmpc.framework.control.simulator import simulate
    from swarmpc.framework.io.scenario import load_scenario

    sc = load_scenario(None, ["scenario.duration_s=0.5", "solver.options.population=10"])
    with caplog.at_level(logging.WARNING, logger="swarmpc.framework.control.simulator"):
        other = simulate(sc, solver_name="pso")
    assert "solver.options (population) are for solver 'apcmpio' (solver.name)" in caplog.text
    assert "'pso', which runs with its defaults; set solver.name=pso" in caplog.text
    assert other.solver_name == "pso"
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="swarmpc.framework.control.simulator"):
        simulate(sc)
    assert "solver.options" not in caplog.text

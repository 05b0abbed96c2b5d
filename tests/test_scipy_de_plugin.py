"""The third-party solver of ``examples/scipy_de_solver`` (scipy's differential evolution),
installed the way a user would.

The plugin directory is copied to a temporary directory and installed with ``python -m pip
install --no-deps --target <tmp>/site`` (without build isolation when this interpreter's
setuptools can build a wheel by itself, as in ``tests/test_box_plugin.py``). Everything that
needs the entry point runs in one fresh interpreter with ``PYTHONPATH=<site>`` prepended, so
the registry of this test process is not changed: discovery, ``check_solver``, seeding, and the
same-instance comparison against APCMPIO on the instances of a 3 s paper run (hard rows on
N_p only, ``mpc.safety_horizon = 0``, to keep the IPOPT reference cheap). The option
checks import the installed module in this process.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from plugin_install import env_with, imported_from, install

from swarmpc.framework.core.errors import ConfigurationError

pytestmark = [
    pytest.mark.long(seconds=22),
    pytest.mark.skipif(
        importlib.util.find_spec("pip") is None,
        reason="pip is not available in this interpreter: the plugin cannot be installed",
    ),
]

PLUGIN_DIR = Path(__file__).resolve().parents[1] / "examples" / "scipy_de_solver"

RUN = textwrap.dedent(
    """
    import inspect, json
    import numpy as np
    from swarmpc.framework.core import registry
    from swarmpc.framework.plugins.contracts import check_solver
    from swarmpc.framework.plugins.contract_instances import contract_problems
    from swarmpc.framework.io.scenario import load_scenario
    from swarmpc.framework.control.simulator import make_solver
    from swarmpc.validation.instances import record_instances
    from swarmpc.validation.same_instance import compare, summarise

    entry = next(e for e in registry.solvers.entries() if e.name == "scipy_de")
    cls = registry.solvers.get("scipy_de")
    out = {"origin": entry.origin, "target": entry.target, "file": inspect.getfile(cls)}
    try:
        check_solver(cls)
        out["contract"] = "ok"
    except Exception as exc:
        out["contract"] = f"{type(exc).__name__}: {exc}"
    solver = make_solver("scipy_de", {})
    out["seeding"] = []
    for p in contract_problems():
        res = [solver.solve(p, p.hold_plan(), np.random.default_rng(s)) for s in (5, 5, 6)]
        out["seeding"].append({
            "U": [r.U.tolist() for r in res], "fun": [r.fun for r in res],
            "nfev": res[0].nfev, "nit": res[0].nit,
        })
    # the hard rows on N_p only: the multi-start IPOPT reference of every instance is then ~3x
    # cheaper, and the plugin solves the same kind of problem
    instances, _ = record_instances(
        load_scenario(None, overrides=["scenario.duration_s=3", "mpc.safety_horizon=0"]),
        every=2,
    )
    # the seeds as the population holds them: decode(encode(plan)), clipped to the box
    out["seeds"] = []
    for inst in instances:
        p = inst.problem
        evs = [p.evaluate(p.decode(p.encode(U))) for U in (inst.warm_start, p.hold_plan())]
        out["seeds"].append(min((e.cost for e in evs if e.feasible), default=None))
    rows = compare(instances, ["apcmpio", "scipy_de"])
    out["rows"], out["summary"] = rows, summarise(rows)
    print(json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The plugin installed with pip into a fresh target directory."""
    return install(PLUGIN_DIR, tmp_path_factory.mktemp("scipy_de_plugin"))


@pytest.fixture(scope="module")
def run(site, tmp_path_factory) -> dict:
    """The JSON printed by :data:`RUN` in a fresh interpreter that sees the plugin."""
    env = env_with(site)
    proc = subprocess.run(
        [sys.executable, "-c", RUN],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path_factory.mktemp("run"),
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def de_module(site):
    """``swarmpc_de`` imported from the installed copy (the site is on sys.path meanwhile)."""
    with imported_from(site, "swarmpc_de") as module:
        yield module


# --- discovery, contract, seeding (subprocess) -----------------------------------------------


def test_scipy_de_is_discovered_through_the_entry_point_and_meets_the_contract(run, site):
    assert run["origin"] == "entry point (swarmpc-scipy-de 0.1.0)"
    assert run["target"] == "swarmpc_de:DifferentialEvolutionSolver"
    assert Path(run["file"]).is_relative_to(site)  # the installed copy, not the sources
    assert run["contract"] == "ok"


def test_same_rng_seed_same_answer_and_the_documented_budget(run):
    """Seeds 5 and 5 give bit-identical plans, seed 6 another one (the rng drives the
    search); every solve evaluates the initial 50 candidates and 51 generations of 50."""
    for case in run["seeding"]:
        a, b, c = (np.array(u) for u in case["U"])
        assert np.array_equal(a, b) and case["fun"][0] == case["fun"][1]
        assert not np.array_equal(a, c)
        assert case["nit"] == 51
        assert case["nfev"] == 50 * (51 + 1)


# --- same-instance comparison with APCMPIO (subprocess) --------------------------------------


def _by_solver(rows: list[dict], solver: str) -> dict[int, dict]:
    return {r["instance"]: r for r in rows if r["solver"] == solver}


def test_same_instance_comparison_includes_scipy_de(run):
    """scipy_de answers every recorded instance, is feasible wherever the multi-start IPOPT
    reference is, and its median gap to the best known cost is finite and below 50 % (a loose
    sanity bound; the measured figure is printed)."""
    rows, summary = run["rows"], run["summary"]
    ref, de, apc = (_by_solver(rows, s) for s in ("reference", "scipy_de", "apcmpio"))
    assert len(ref) == summary["instances"] > 0
    assert set(de) == set(ref) == set(apc)
    for i, r in ref.items():
        if r["feasible"]:
            assert de[i]["feasible"], f"instance {i}: scipy_de infeasible, reference feasible"
    assert summary["scipy_de"]["infeasible_instances"] == 0
    gap = summary["scipy_de"]["gap_median"]
    assert math.isfinite(gap) and 0.0 <= gap < 0.5
    print(
        json.dumps(
            {
                s: {k: summary[s][k] for k in ("gap_median", "gap_max", "time_median_ms")}
                for s in ("apcmpio", "scipy_de")
            }
        )
    )


def test_answer_is_never_worse_than_the_seeded_plans(run):
    """The warm start and the hold plan are members of the initial population and the answer
    is the Deb-best of every evaluated candidate: no worse than the better feasible seed."""
    de = _by_solver(run["rows"], "scipy_de")
    checked = 0
    for i, seed_cost in enumerate(run["seeds"]):
        if seed_cost is not None:
            assert de[i]["feasible"]
            assert de[i]["cost"] <= seed_cost + 1e-9 * abs(seed_cost)
            checked += 1
    assert checked > 0


# --- options (this process) ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "key", "message"),
    [
        ({"popsize": 4}, "popsize", "must be an integer >= 5 (scipy needs 5 candidates), got 4"),
        ({"maxiter": -1}, "maxiter", "must be an integer >= 0, got -1"),
        ({"maxiter": 2.5}, "maxiter", "must be an integer >= 0, got 2.5"),
        ({"tol": -0.1}, "tol", "must be a finite number >= 0, got -0.1"),
        ({"recombination": 1.5}, "recombination", "must be a finite number in [0, 1]"),
        ({"mutation": (0.5, 2.5)}, "mutation", "must be a finite number in [0, 2], got 2.5"),
        ({"mutation": (0.1, 0.2, 0.3)}, "mutation", "must be a number or a pair [low, high]"),
        ({"strategy": "best3bin"}, "strategy", "must be one of 'best1bin', 'best1exp'"),
        ({"init": "sobol"}, "init", "must be one of 'latinhypercube', 'random', got 'sobol'"),
        ({"penalty": 0.0}, "penalty", "must be a finite number > 0, got 0.0"),
        ({"polish": "yes"}, "polish", "must be true or false, got 'yes' (a string)"),
    ],
)
def test_bad_option_names_the_key(de_module, options, key, message):
    with pytest.raises(ConfigurationError) as err:
        de_module.DifferentialEvolutionSolver(**options)
    assert err.value.path == f"solver.options.{key}"
    assert message in str(err.value)


def test_options_record_the_defaults_and_an_ordered_dither_pair(de_module):
    opts = de_module.DifferentialEvolutionSolver(mutation=[1.0, 0.5]).options()
    assert opts["mutation"] == (0.5, 1.0)  # a TOML array, ordered for scipy's dithering
    assert (opts["popsize"], opts["maxiter"], opts["tol"], opts["polish"]) == (50, 51, 0.0, False)

"""IPOPT keeps a bounded number of nlpsol instances (one per problem structure)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.problem import padded
from swarmpc.framework.plugins.contract_instances import contract_problems

pytest.importorskip("casadi")


def _solve(solver, problem):
    return solver.solve(problem, None, np.random.default_rng(0))


def test_least_recently_used_structure_is_dropped():
    from swarmpc.solvers.ipopt import IpoptSolver

    first, second, _ = contract_problems()
    bounded = IpoptSolver(max_structures=1)
    a1 = _solve(bounded, first)
    _solve(bounded, second)
    assert len(bounded._state["solvers"]) == 1
    # the first structure was dropped: solving it again builds it anew and, untagged, from
    # no memory: bit-identical to a fresh solver's
    again = _solve(bounded, first)
    fresh = _solve(IpoptSolver(), first)
    assert len(bounded._state["solvers"]) == 1
    np.testing.assert_array_equal(again.U, fresh.U)
    np.testing.assert_array_equal(a1.U, fresh.U)
    assert again.feasible


def test_multipliers_are_kept_per_tag_for_the_latest_structure():
    from swarmpc.solvers.ipopt import IpoptSolver

    first, second, _ = contract_problems()
    solver = IpoptSolver(max_structures=1)
    _solve(solver, first)  # untagged: nothing remembered
    assert solver._state["multipliers"] == {}
    first.tag, second.tag = ("a", "xy"), ("b", "xy")
    try:
        _solve(solver, first)
        _solve(solver, second)  # evicts the first structure's nlpsol, not its multipliers
        assert len(solver._state["solvers"]) == 1
        assert set(solver._state["multipliers"]) == {("a", "xy"), ("b", "xy")}
        assert solver._state["multipliers"][("a", "xy")][0] == padded(first).structure_key()
        second.tag = ("a", "xy")  # the same subproblem, now of another structure
        _solve(solver, second)
        assert solver._state["multipliers"][("a", "xy")][0] == padded(second).structure_key()
    finally:
        first.tag = second.tag = None


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_max_structures_must_be_a_positive_integer(bad):
    from swarmpc.solvers.ipopt import IpoptSolver

    with pytest.raises(ConfigurationError, match="solver.options.max_structures"):
        IpoptSolver(max_structures=bad)

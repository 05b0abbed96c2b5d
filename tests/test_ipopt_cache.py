"""IPOPT keeps a bounded number of nlpsol instances (one per problem structure)."""

from __future__ import annotations

import numpy as np
import pytest

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.plugins.contract_instances import contract_problems

pytest.importorskip("casadi")


def _solve(solver, problem):
    return solver.solve(problem, None, np.random.default_rng(0))


def test_least_recently_used_structure_is_dropped_with_its_multipliers():
    from swarmpc.solvers.ipopt import IpoptSolver

    first, second, _ = contract_problems()
    bounded = IpoptSolver(max_structures=1)
    a1 = _solve(bounded, first)
    _solve(bounded, second)
    assert len(bounded._state["solvers"]) == 1
    # the first structure was dropped with its multipliers: solving it again is a cold first
    # solve, bit-identical to a fresh solver's
    again = _solve(bounded, first)
    fresh = _solve(IpoptSolver(), first)
    assert len(bounded._state["solvers"]) == 1
    np.testing.assert_array_equal(again.U, fresh.U)
    np.testing.assert_array_equal(a1.U, fresh.U)
    assert again.feasible


def test_a_warm_structure_reuses_its_multipliers():
    from swarmpc.solvers.ipopt import IpoptSolver

    first, second, _ = contract_problems()
    solver = IpoptSolver(max_structures=2)
    _solve(solver, first)
    _solve(solver, second)
    assert len(solver._state["solvers"]) == 2
    assert len(solver._state["multipliers"]) == 2


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_max_structures_must_be_a_positive_integer(bad):
    from swarmpc.solvers.ipopt import IpoptSolver

    with pytest.raises(ConfigurationError, match="solver.options.max_structures"):
        IpoptSolver(max_structures=bad)

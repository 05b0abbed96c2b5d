"""Recorded MPC instances: every subproblem a closed-loop run solved, enough to re-solve it.

A closed-loop run with :func:`record_instances` keeps each
:class:`~swarmpc.framework.core.problem.MPCProblem` (its parameters: state at k, reference,
horizon, active terms, neighbour plans, required clearances) with the warm start the
controller gave the solver. Re-solving an instance with any solver therefore solves exactly
the problem the closed loop posed (the same-instance comparison; the solve-step benchmark).

Phases (for the per-phase distributions), the first that applies:

``"obstacle nearby"``
    at least one obstacle avoidance term is on (eqs. 12-18; "detected" as in
    docs/paper_reading.md, eq. 23).
``"formation change"``
    a formation change time lies in [t_k - ``settle_s``, t_k + N_p tau] (the schedule
    switches within the horizon, or switched less than ``settle_s`` ago).
``"open flight"``
    otherwise.
"""

from __future__ import annotations

import dataclasses
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.results import atomic_write
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.problem import MPCProblem
from swarmpc.framework.core.schema import check_integer

PHASES = ("open flight", "obstacle nearby", "formation change")
#: version of the pickled instance file layout
FILE_VERSION = 1


@dataclasses.dataclass
class Instance:
    """One recorded MPC subproblem.

    Attributes
    ----------
    index
        Position in the recording (0-based, in solve order).
    k, t
        Sample index and time t_k (s).
    uav
        UAV index.
    part
        ``"xy"``, ``"z"`` (semi-decoupled subproblems) or ``"xyz"`` (coupled).
    phase
        One of :data:`PHASES`.
    problem
        The problem as posed.
    warm_start
        The control sequence (N_m, n_u) the controller passed to the solver.
    """

    index: int
    k: int
    t: float
    uav: int
    part: str
    phase: str
    problem: MPCProblem
    warm_start: np.ndarray


def classify(problem: MPCProblem, t: float, change_times: Sequence[float], settle_s: float) -> str:
    """Phase of an instance (see the module docstring)."""
    if len(problem.oxy) + len(problem.oz) > 0:
        return "obstacle nearby"
    t_end = t + problem.horizon * problem.dt
    if any(t - settle_s <= tc <= t_end for tc in change_times):
        return "formation change"
    return "open flight"


def record_instances(
    scenario: Any,
    *,
    solver_name: str | None = None,
    seed: int | None = None,
    every: int = 1,
    settle_s: float = 10.0,
) -> tuple[list[Instance], Any]:
    """Run the closed loop of ``scenario`` and record its MPC instances.

    Parameters
    ----------
    scenario
        A loaded scenario.
    solver_name
        Solver that drives the closed loop (default: the scenario's).
    seed
        Seed (default: the scenario's).
    every
        Keep the instances of every ``every``-th step (>= 1).
    settle_s
        Formation-change window after a change (s), see :func:`classify`.

    Returns
    -------
    (list of Instance, RunResult)
    """
    check_integer(every, "every", 1)
    changes = scenario.formation.change_times
    out: list[Instance] = []

    def hook(problem: MPCProblem, meta: dict[str, Any]) -> None:
        k = int(meta["k"])
        if k % every:
            return
        t = k * scenario.dt
        out.append(
            Instance(
                index=len(out),
                k=k,
                t=t,
                uav=int(meta["uav"]),
                part=str(meta["part"]),
                phase=classify(problem, t, changes, settle_s),
                problem=problem,
                warm_start=np.array(meta["warm_start"], dtype=float),
            )
        )

    run = simulate(scenario, solver_name=solver_name, seed=seed, problem_hook=hook)
    return out, run


def save_instances(instances: Sequence[Instance], path: str | Path) -> Path:
    """Write ``instances`` to ``path`` (pickle; same swarmpc version to read back)."""
    path = Path(path)
    data = pickle.dumps({"version": FILE_VERSION, "instances": list(instances)})
    atomic_write(path, data)
    return path


def load_instances(path: str | Path) -> list[Instance]:
    """Read instances written by :func:`save_instances`."""
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"no such instance file: {path}", "instances")
    with path.open("rb") as fh:
        data = pickle.load(fh)  # noqa: S301 - files written by save_instances
    if not isinstance(data, dict) or data.get("version") != FILE_VERSION:
        raise ConfigurationError(
            f"{path} is not a swarmpc instance file of version {FILE_VERSION}", "instances"
        )
    return list(data["instances"])

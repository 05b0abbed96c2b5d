"""A distributed stack: one single-UAV controller per node, nodes talk only by broadcast.

Three nodes fly the first three UAVs of the shipped paper scenario (its model, obstacles,
leader and formation). A node knows its own state, the shared mission (virtual leader and
formation schedule) and what the others broadcast on a :class:`Bus`; nothing else. Every
sample k:

1. each node broadcasts its :class:`~swarmpc.framework.control.uav_controller.PriorityClaim`
   (threat level, distance to the leader and to its slot, section 3.3);
2. each node computes the ranks from the claims it received (the same on every node);
3. the nodes solve in rank order, each against the plans broadcast so far at sample k (the
   higher-priority ones) and the plans the lower-priority ones broadcast at k - 1 (hard
   separation rows only, ``mpc.lower_priority_rows``), and broadcasts its own plan;
4. each node applies its control to its own vehicle (eq. 3).

Run::

    python examples/distributed_uav.py [--steps 20] [--uavs 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools

import numpy as np

from swarmpc.framework.control.simulator import make_solver
from swarmpc.framework.control.uav_controller import (
    NeighbourPlan,
    PriorityClaim,
    UAVController,
    UAVRecord,
    agree_priorities,
)
from swarmpc.framework.io.scenario import Scenario, load_scenario
from swarmpc.framework.mission.formation import desired_states


class Bus:
    """Broadcast medium: the latest claim and plan of every sender."""

    def __init__(self) -> None:
        self.claims: dict[int, tuple[int, PriorityClaim]] = {}
        self.plans: dict[int, NeighbourPlan] = {}

    def publish_claim(self, k: int, claim: PriorityClaim) -> None:
        self.claims[claim.uav_id] = (k, claim)

    def publish_plan(self, plan: NeighbourPlan) -> None:
        self.plans[plan.uav_id] = plan

    def claims_at(self, k: int) -> list[PriorityClaim]:
        """Every claim made at sample ``k`` (the receiver's own included)."""
        return [c for kc, c in self.claims.values() if kc == k]

    def plans_at(self, k: int, receiver: int, ranks: dict[int, int]) -> list[NeighbourPlan]:
        """The other nodes' newest plans, made at sample ``k`` (those that have solved) or
        ``k - 1`` (the others), stamped with this step's ``ranks``."""
        return [
            dataclasses.replace(p, priority=ranks[p.uav_id])
            for p in self.plans.values()
            if p.uav_id != receiver and p.k in (k, k - 1)
        ]


@dataclasses.dataclass
class Node:
    """One UAV: its controller, its vehicle state (n_x,) and its slot reference (T, 4)."""

    controller: UAVController
    state: np.ndarray
    reference: np.ndarray
    leader: np.ndarray

    @property
    def uav_id(self) -> int:
        return self.controller.uav_id

    def reference_at(self, k: int) -> np.ndarray:
        """Desired x, y, z, psi over the longest horizon from sample k, (max(N_p) + 1, 4)."""
        return self.reference[k : k + self.controller.max_horizon + 1]

    def claim(self, k: int, bus: Bus) -> None:
        ctrl = self.controller
        claim = ctrl.priority_claim(self.state, self.reference_at(k), self.leader[k], k)
        bus.publish_claim(k, claim)

    def solve(self, k: int, bus: Bus) -> UAVRecord:
        ranks = agree_priorities(bus.claims_at(k))
        ctrl = self.controller
        rec = ctrl.step(
            k,
            self.state,
            self.reference_at(k),
            bus.plans_at(k, self.uav_id, ranks),
            priority=ranks[self.uav_id],
        )
        bus.publish_plan(ctrl.neighbour_plan(rec, k))
        return rec

    def apply(self, control: np.ndarray) -> None:
        ctrl = self.controller
        self.state = ctrl.model.step_batch(self.state, control, ctrl.dt)


@dataclasses.dataclass
class DistributedRun:
    """What :func:`main` flew: states (K + 1, n, n_x), controls (K, n, n_u), statuses (K, n)."""

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    status: list[list[str]]
    min_separation: float


def build_nodes(sc: Scenario, n_uav: int, n_steps: int) -> list[Node]:
    """One node per UAV ``0 .. n_uav - 1`` of ``sc``, each with its own solver instance."""
    hmax = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    leader = sc.leader.states(n_steps + hmax + 1)
    offsets = sc.formation.offsets_over(sc.dt * np.arange(len(leader)))[:, :n_uav]
    slots = desired_states(leader, offsets)  # (T, n_uav, 4)
    nodes = []
    for i in range(n_uav):
        ctrl = UAVController(
            uav_id=i,
            model=sc.model,
            obstacles=sc.obstacles,
            settings=sc.mpc,
            solver=make_solver(sc.solver_name, sc.solver_options),
            dt=sc.dt,
            seed=sc.seed,
        )
        nodes.append(Node(ctrl, sc.initial_states[i].copy(), slots[:, i], leader))
    return nodes


def min_separation(states: np.ndarray, position_indices: tuple[int, int, int]) -> float:
    """Smallest pairwise distance (m) over all samples of states (K, n, n_x)."""
    p = states[..., list(position_indices)]
    pairs = itertools.combinations(range(p.shape[1]), 2)
    return min(float(np.linalg.norm(p[:, a] - p[:, b], axis=-1).min()) for a, b in pairs)


def main(n_steps: int = 20, n_uav: int = 3, print_every: int = 4) -> DistributedRun:
    """Fly ``n_steps`` samples with ``n_uav`` nodes and print a short table.

    Parameters
    ----------
    n_steps
        Number of MPC steps (0.5 s each in the paper scenario).
    n_uav
        Number of nodes (1 .. 6, the first UAVs of the paper scenario).
    print_every
        Print the table row of every node every this many steps.
    """
    sc = load_scenario(None)
    if not 1 <= n_uav <= sc.n_uav:
        raise ValueError(f"n_uav must be in 1 .. {sc.n_uav} (the paper scenario), got {n_uav}")
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    nodes = build_nodes(sc, n_uav, n_steps)
    bus = Bus()
    model = sc.model
    ix, iy, iz = model.position_indices
    states = np.zeros((n_steps + 1, n_uav, model.n_x))
    controls = np.zeros((n_steps, n_uav, model.n_u))
    states[0] = [nd.state for nd in nodes]
    status: list[list[str]] = []
    print(f"{'t [s]':>6} {'uav':>4} {'x [m]':>9} {'y [m]':>9} {'z [m]':>8}  status")
    for k in range(n_steps):
        for nd in nodes:
            nd.claim(k, bus)
        ranks = agree_priorities(bus.claims_at(k))  # what every node computes for itself
        recs = {uid: nodes[uid].solve(k, bus) for uid in ranks}
        for nd in nodes:
            nd.apply(recs[nd.uav_id].control)
        states[k + 1] = [nd.state for nd in nodes]
        controls[k] = [recs[i].control for i in range(n_uav)]
        status.append([recs[i].status for i in range(n_uav)])
        if k % print_every == 0 or k == n_steps - 1:  # state at k and the status of step k
            for i, x in enumerate(states[k]):
                t = k * sc.dt
                print(f"{t:6.1f} {i + 1:4d} {x[ix]:9.2f} {x[iy]:9.2f} {x[iz]:8.2f}  {status[k][i]}")
    sep = min_separation(states, (ix, iy, iz))
    print(f"min separation {sep:.2f} m (required 2 R^p = {2 * sc.mpc.protection_radius:g} m)")
    return DistributedRun(sc.dt * np.arange(n_steps + 1), states, controls, status, sep)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20, help="MPC steps of 0.5 s (default 20)")
    parser.add_argument("--uavs", type=int, default=3, help="number of nodes, 1-6 (default 3)")
    args = parser.parse_args()
    try:
        main(args.steps, args.uavs)
    except ValueError as exc:
        parser.error(str(exc))

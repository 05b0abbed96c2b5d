"""Priority rules of section 3.3 and the horizon switch of eq. 23."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmpc.framework.core.protocols import Activation, Obstacle


def threat_level(activations: Sequence[Activation], obstacles: Sequence[Obstacle]) -> int:
    """Rule (1): the highest threat rank among the obstacles this UAV must avoid (0: none)."""
    ranks = [type(o).threat_rank for o, a in zip(obstacles, activations, strict=True) if a.detected]
    return max(ranks, default=0)


def priority_order(
    threat: np.ndarray, dist_leader: np.ndarray, dist_slot: np.ndarray
) -> np.ndarray:
    """UAV indices from highest to lowest priority (section 3.3, rules 1 > 2 > 3).

    Parameters
    ----------
    threat
        Rule 1: threat level per UAV (higher first), shape (n,).
    dist_leader
        Rule 2: distance to the virtual leader (m), closer first.
    dist_slot
        Rule 3: distance to the UAV's anticipated position (m), closer first.
    """
    n = len(threat)
    return np.array(
        sorted(
            range(n), key=lambda i: (-int(threat[i]), float(dist_leader[i]), float(dist_slot[i]), i)
        ),
        dtype=int,
    )


def hold_order(
    ranks: dict[int, int], previous: dict[int, int], positions: np.ndarray, radius: float
) -> dict[int, int]:
    """Ranks that keep the previous order of every pair closer than ``radius``.

    Over a faulty link (``faults.priority_hold_m``): a pair of UAVs that are within
    ``radius`` of each other keeps the order it had at the previous sample, so the UAV that
    has been keeping the separation row of the pair (the lower one, against the other's
    stale plan) goes on keeping it; every other pair follows ``ranks`` (section 3.3). The
    result is the topological order of the held pairs (acyclic: they come from one total
    order), ties broken by ``ranks``, so it is one total order on which every UAV agrees.

    Parameters
    ----------
    ranks
        ``uav_id -> rank`` of this sample's agreement (1 = highest).
    previous
        ``uav_id -> rank`` applied at the previous sample.
    positions
        Positions (m) at this sample, shape (n, 3), row ``i`` for ``uav_id`` ``i``.
    radius
        Hold distance (m); 0 holds nothing.

    Returns
    -------
    dict
        ``uav_id -> rank`` (1 = highest), iteration order the priority order.
    """
    ids = sorted(ranks, key=ranks.__getitem__)
    if radius <= 0 or set(previous) != set(ranks):
        return {u: r for r, u in enumerate(ids, start=1)}
    pos = np.asarray(positions, dtype=float)[ids]
    prev = np.array([previous[u] for u in ids])
    close = np.linalg.norm(pos[:, None] - pos[None], axis=-1) < radius  # (n, n), by ids order
    held = close & (prev[:, None] < prev[None])  # [a, b]: a is held above b
    above = {b: {ids[a] for a in np.flatnonzero(held[:, q])} for q, b in enumerate(ids)}
    order: list[int] = []
    placed: set[int] = set()
    while len(order) < len(ids):
        nxt = next(u for u in ids if u not in placed and above[u] <= placed)
        order.append(nxt)
        placed.add(nxt)
    return {u: r for r, u in enumerate(order, start=1)}


def horizon_for(activations: Sequence[Activation], rule: str, long: int, short: int) -> int:
    """Eq. 23: N_p_s when an obstacle is detected, else N_p_l.

    ``rule="avoidance_term_on"`` (docs/paper_reading.md, eq. 23): detected = within d^d and an
    avoidance term on;
    ``rule="within_distance"``: any obstacle within d^d (the literal text).
    """
    if rule == "within_distance":
        hit = any(a.within_detection for a in activations)
    else:
        hit = any(a.detected for a in activations)
    return short if hit else long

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

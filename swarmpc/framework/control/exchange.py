"""What one UAV's controller publishes and reads (section 3.3): the record of its step
(:class:`UAVRecord`), the plan it broadcasts (:class:`NeighbourPlan`), the claim from which
every node computes the same priority order (:class:`PriorityClaim`,
:func:`agree_priorities`). Produced and consumed by
:class:`swarmpc.framework.control.uav_controller.UAVController`; a distributed stack sends
these over its links."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from swarmpc.framework.control.priority import priority_order
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.protocols import SolveResult

__all__ = ["NeighbourPlan", "PriorityClaim", "UAVRecord", "agree_priorities"]


@dataclasses.dataclass
class UAVRecord:
    """What the controller decided for one UAV at one step.

    Attributes
    ----------
    control
        Applied control U(k), shape (n_u,).
    plan
        Control sequence (N_m, n_u) of which ``control`` is the first row.
    trajectory
        Predicted states (N_p + 1, n_x) under ``plan``.
    horizon, priority
        N_p used and priority rank (1 = highest).
    active
        ``(obstacle name, mode)`` of each obstacle whose avoidance term is on.
    cost, violation, feasible
        Shared-definition figures of ``plan``.
    status
        ``"ok"``; ``"recovered:<status>"`` when a subproblem's solver failed but the final
        plan is feasible; else the failing solver status (or ``"infeasible"``). A plugin that
        raised gives ``"error:<ExceptionName>"``, one that returned NaN / inf controls
        ``"non_finite_controls"`` (module docstring).
    fallback
        None, or which fallback of the chain (module docstring) produced ``plan``.
    solve_time
        Wall time of the solves of this UAV at this step (s).
    results
        The raw solver results (one per subproblem).
    safety
        The safety layer's verdict (docs/safety.md): None when the plan of the fallback
        chain holds every hard row over the safety horizon (certified); ``"manoeuvre:<name>"``
        when it did not and the certified manoeuvre ``<name>`` of the library replaced it;
        ``"uncertified"`` when no candidate holds every row (the safest by
        :meth:`MPCProblem.hazard_key` is applied and a warning logged).
    """

    control: np.ndarray
    plan: np.ndarray
    trajectory: np.ndarray
    horizon: int
    priority: int
    active: list[tuple[str, str]]
    cost: float
    violation: float
    feasible: bool
    status: str
    fallback: str | None
    solve_time: float
    results: list[SolveResult]
    safety: str | None = None


@dataclasses.dataclass(frozen=True)
class NeighbourPlan:
    """The plan a UAV broadcasts to the others.

    Attributes
    ----------
    uav_id
        Index of the broadcasting UAV.
    positions
        Its predicted positions x, y, z (m), shape (m, 3), ``positions[0]`` at sample ``k``
        (the :attr:`UAVRecord.trajectory` position columns).
    priority
        Its rank in the receiver's current priority agreement (1 = highest);
        :meth:`UAVController.neighbour_plan` stamps the rank of the step it planned. A stack
        that reuses an older plan restamps it: ``dataclasses.replace(plan, priority=rank)``.
    k
        Sample index of ``positions[0]``; None means "the receiver's current sample". A plan
        from an earlier sample is advanced by the difference (its first rows dropped; missing
        samples at the end are extrapolated at constant velocity).
    margin
        Extra separation (m) the receiver keeps from this plan on top of 2 R^p: how far the
        sender may have deviated from it since it was computed (a stale, extrapolated or noisy
        plan; 0 for a plan of the current step over a perfect link).
    """

    uav_id: int
    positions: np.ndarray
    priority: int
    k: int | None = None
    margin: float = 0.0


@dataclasses.dataclass(frozen=True)
class PriorityClaim:
    """What a UAV shares so that every node computes the same priority order (section 3.3).

    Attributes
    ----------
    uav_id
        Index of the UAV.
    threat
        Rule 1: highest threat rank of the obstacles it must avoid (0: none).
    dist_leader
        Rule 2: distance to the virtual leader (m).
    dist_slot
        Rule 3: distance to its anticipated position, the reference at k (m).
    """

    uav_id: int
    threat: int
    dist_leader: float
    dist_slot: float


def agree_priorities(claims: Sequence[PriorityClaim]) -> dict[int, int]:
    """Priority ranks from the claims of all UAVs (rules 1 > 2 > 3 of section 3.3).

    The result does not depend on the order in which the claims arrived: ties are broken by
    ``uav_id``, so every node of a distributed stack reaches the same ranks.

    Parameters
    ----------
    claims
        One :class:`PriorityClaim` per UAV (distinct ``uav_id``).

    Returns
    -------
    dict
        ``uav_id -> rank`` with rank 1 = highest priority; iteration order is the priority
        order.
    """
    by_id = sorted(claims, key=lambda c: c.uav_id)
    ids = [c.uav_id for c in by_id]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ConfigurationError(f"two claims have uav_id {dup}; one claim per UAV", "claims")
    order = priority_order(
        np.array([c.threat for c in by_id]),
        np.array([c.dist_leader for c in by_id]),
        np.array([c.dist_slot for c in by_id]),
    )
    return {ids[j]: rank for rank, j in enumerate(order, start=1)}

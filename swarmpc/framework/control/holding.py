"""A holding circle for the virtual leader when its path runs into a structure.

The paper's reference (section 2.3, Table 3) is a pre-planned path, and every course of the
paper is passable along it. A user's reference may not be: it can run into a wall without an
opening, or into the back of a box canyon. The UAVs of the paper's model
cannot stop (v_min = 5 m/s) and turn at most 10 deg/s, so a formation that follows such a
reference to the structure is caught in a dead end that no finite safety horizon can see
early enough (docs/safety.md, Limits: each UAV alone turns away into the others, or into a
corner). What a guidance stack does with a blocked path is to hold: here the virtual leader
leaves its path before the structure for a holding circle that the whole formation fits in,
and flies it for the rest of the mission, so the formation circles together in free space.

The rule (``mpc.blocked_reference = "hold"``, the default; ``"off"``: the path as given)
-----------------------------------------------------------------------------------------
1. **Blocked.** The leader's path (every sample the controller sees, the reference rows
   included) meets a structure where the leader, on the straight segment between two
   samples (tested every :data:`SUBSTEP_M` m), first comes within R^p of a static box or
   wall (the kinds that are grouped into structures,
   :data:`swarmpc.obstacles.groups.GROUPABLE`). It is *blocked* there when it is a dead end
   (:func:`dead_end`): no way for a UAV, keeping R^p from every static obstacle and the
   workspace's sides, joins the path before the structure to the path after it within
   ``mpc.hold_search_width_m`` of the path near the structure (an opening, a way over or
   round the structure within reach is used by the paper's terms and the groups' rules, and
   is not a dead end). The paper's spheres, cylinders and hemispheres, plugin kinds and
   moving obstacles never block: the paper's own terms (eqs. 12-18) take the formation round
   or over them.
2. **The circle.** The leader holds at yaw rate ``w = mpc.hold_yaw_rate_degps`` on a circle
   of radius ``R = rho_f + mpc.hold_slot_speed_mps / w``, where rho_f is the largest
   horizontal distance of a formation slot from the leader from then on, at speed ``w R``:
   the innermost slot then moves at ``hold_slot_speed_mps`` or faster (the paper's v_min =
   5 m/s by default, so no UAV is asked to fly slower than it can) and every slot turns at
   ``w`` (8 deg/s by default, within the paper's 10 deg/s). The circle leaves the path
   tangentially at a sample k_h: the latest sample before the blocked one from which the
   leader's circle, integrated sample by sample like a leader segment (eq. 3's kinematics),
   puts every formation slot (eq. 6) at least ``R^p + h / 2`` (h: the longest step of a
   slot) from every static obstacle of any kind and from the workspace's sides at every
   sample (signed distances, which are 1-Lipschitz: every slot then keeps R^p along every
   step of the circle). Both turning directions are tried; the one with the larger smallest
   clearance is flown (right on a tie).
3. **No circle fits** before the blocked sample: the path is flown as given, and the run says
   so (a warning and ``summary.json``'s ``leader_hold``).

The hold changes the reference only: the MPC, its hard rows and the safety layer are the same.
A path that is not blocked is flown exactly as before (the rule does not touch it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core.protocols import Obstacle
from swarmpc.framework.mission.formation import desired_positions
from swarmpc.obstacles.groups import GROUPABLE

__all__ = ["LeaderHold", "blocked_sample", "dead_end", "hold_leader", "leader_states"]

# indices into the leader state [x, y, v, psi, z, lambda] (swarmpc.framework.mission.leader)
_X, _Y, _V, _PSI, _Z, _LAMBDA = range(6)

#: longest piece (m) of a leader step on which :func:`blocked_sample` tests the clearance
SUBSTEP_M = 0.25
#: most cells of the free-space grid of :func:`dead_end`
MAX_CELLS = 8_000_000


@dataclasses.dataclass(frozen=True)
class LeaderHold:
    """What the blocked-path rule did (module docstring).

    Attributes
    ----------
    t_blocked_s
        Time (s) of the first blocked sample of the given path.
    blocked_by
        The name of the structure (box or wall) that blocks it.
    t_hold_s
        Time (s) at which the leader leaves its path for the circle; None when no circle fits
        (the path is then flown as given).
    turn
        ``"right"`` (positive yaw rate, from +Y towards +X) or ``"left"``; None without a hold.
    radius_m, speed_mps
        The circle's radius (m) and the leader's speed on it (m/s).
    centre_m
        The circle's centre (x, y, z) (m); None without a hold.
    clearance_m
        Smallest clearance (m) of a formation slot on the circle from a static obstacle or a
        workspace side along every step (step 2): at least R^p when a circle is flown.
    """

    t_blocked_s: float
    blocked_by: str
    t_hold_s: float | None
    turn: str | None
    radius_m: float
    speed_mps: float
    centre_m: tuple[float, float, float] | None
    clearance_m: float | None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (``summary.json``'s ``leader_hold``)."""
        return dataclasses.asdict(self) | {
            "centre_m": None if self.centre_m is None else list(self.centre_m)
        }

    def describe(self) -> str:
        """One line for the run's log."""
        head = f"the leader's path is blocked by {self.blocked_by} at t = {self.t_blocked_s:g} s"
        if self.t_hold_s is None:
            return (
                f"{head}, and no holding circle of radius {self.radius_m:.1f} m fits before it: "
                "the path is flown as given (mpc.blocked_reference)"
            )
        cx, cy, cz = self.centre_m or (0.0, 0.0, 0.0)
        return (
            f"{head}: the leader holds from t = {self.t_hold_s:g} s on a circle of radius "
            f"{self.radius_m:.1f} m turning {self.turn} round ({cx:.1f}, {cy:.1f}, {cz:.1f}) m "
            f"at {self.speed_mps:.2f} m/s (mpc.blocked_reference = 'hold')"
        )


def _structures(obstacles: Sequence[Obstacle]) -> list[Obstacle]:
    return [o for o in obstacles if isinstance(o, GROUPABLE) and not o.moving]


def _static_clearance(
    points: np.ndarray, obstacles: Sequence[Obstacle], workspace: Any
) -> np.ndarray:
    """Clearance (m) of points (..., 3) from the nearest static obstacle or workspace side,
    shape (...): the smallest signed distance (inf when there is nothing to keep clear of)."""
    out = np.full(np.shape(points)[:-1], np.inf)
    for o in obstacles:
        if not o.moving:
            out = np.minimum(out, o.signed_distance(points))
    if workspace is not None and workspace.bounded:
        out = np.minimum(out, np.min(workspace.margins(points), axis=-1))
    return out


def _free_space(
    lo: np.ndarray,
    shape: tuple[int, int, int],
    cell: float,
    obstacles: Sequence[Obstacle],
    workspace: Any,
    protection_radius: float,
) -> np.ndarray:
    """Cells (shape) whose centre keeps R^p less half the cell's diagonal from every static
    obstacle and the workspace's sides: a UAV's free space, erring towards free (a gap a
    cell too narrow connects; none that is wide enough is closed)."""
    axes = [lo[i] + cell * (0.5 + np.arange(shape[i])) for i in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    need = protection_radius - 0.5 * math.sqrt(3.0) * cell
    return _static_clearance(grid, obstacles, workspace) >= need


def dead_end(
    positions: np.ndarray,
    k_blocked: int,
    obstacles: Sequence[Obstacle],
    workspace: Any,
    protection_radius: float,
    width: float,
    cell: float = 1.0,
) -> bool:
    """Is the leader's path, blocked at sample ``k_blocked``, a dead end (step 1)?

    It is unless a UAV's free space (every static obstacle and the workspace's sides kept at
    R^p, on cells of ``cell`` m) joins the last sample before the block to the first sample
    after it that is clear of the structures again, within ``width`` m (horizontally) of the
    part of the path from ``width`` m (along the path) before the block to ``width`` m after
    that sample, at every altitude within ``width`` of it and the workspace: through an
    opening, over or round the structure. A way that leaves that part, such as flying back
    out of a box canyon and round it, is not sought (the MPC, which sees the obstacles
    ahead, does not find it either). A path that never clears the structure again is a dead
    end."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    p = np.asarray(positions, dtype=float)
    structures = _structures(obstacles)
    clear = np.ones(len(p), dtype=bool)
    for o in structures:
        clear &= np.asarray(o.signed_distance(p)) >= protection_radius
    after = np.flatnonzero(clear[k_blocked:])
    if not len(after) or k_blocked == 0:
        return True
    k_after = k_blocked + int(after[0])
    # the part of the path within `width` of the structure (by length along the path)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    part = p[(arc >= arc[k_blocked - 1] - width) & (arc <= arc[k_after] + width)]
    lo = part.min(axis=0) - width
    hi = part.max(axis=0) + width
    if workspace is not None and workspace.bounded:
        r = workspace.row()
        lo = np.maximum(lo, r[0::2])
        hi = np.minimum(hi, r[1::2])
    # cells of `cell` m, coarser for a very large region (at most MAX_CELLS; coarser cells
    # err further towards free, so a dead end may be missed, never a way through closed)
    cell = max(cell, float(np.prod(hi - lo) / MAX_CELLS) ** (1.0 / 3.0))
    shape = tuple(int(max(math.ceil((hi[i] - lo[i]) / cell), 1)) for i in range(3))
    free = _free_space(lo, shape, cell, obstacles, workspace, protection_radius)
    # only the cells within `width` of that part of the path (horizontally)
    xs = lo[0] + cell * (0.5 + np.arange(shape[0]))
    ys = lo[1] + cell * (0.5 + np.arange(shape[1]))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    near, _ = cKDTree(part[:, :2]).query(np.column_stack([gx.ravel(), gy.ravel()]))
    free &= (near.reshape(shape[:2]) <= width)[:, :, None]
    labels, _ = ndimage.label(free)

    def label_at(q: np.ndarray) -> int:
        idx = np.clip(((q - lo) / cell).astype(int), 0, np.array(shape) - 1)
        here = labels[tuple(idx)]
        if here:
            return int(here)
        # the nearest free cell within two cells (the sample may sit on a cell's edge)
        sl = tuple(slice(max(i - 2, 0), i + 3) for i in idx)
        found = labels[sl][labels[sl] > 0]
        return int(found[0]) if len(found) else 0

    a, b = label_at(p[k_blocked - 1]), label_at(p[k_after])
    return not (a and b and a == b)


def blocked_sample(
    positions: np.ndarray, obstacles: Sequence[Obstacle], protection_radius: float
) -> tuple[int, str] | None:
    """Where a leader path first comes within R^p of a static box or wall, and its name.

    The path is tested along every step (the leader moves on the straight segment between
    two samples), on points at most :data:`SUBSTEP_M` apart, so a fast leader does not
    jump a thin wall between two samples.

    Parameters
    ----------
    positions
        Leader positions (x, y, z) per sample, shape (T, 3) (m).
    obstacles
        The course's obstacles (only static boxes and walls can block).
    protection_radius
        R^p (m).

    Returns
    -------
    (int, str) or None
        The first sample at or after the first such point, and the obstacle's name; None
        when no structure is met.
    """
    p = np.asarray(positions, dtype=float)
    structures = _structures(obstacles)
    if not structures or len(p) == 0:
        return None
    steps = np.diff(p, axis=0)  # (T - 1, 3)
    longest = float(np.max(np.linalg.norm(steps, axis=1), initial=0.0))
    pieces = max(int(math.ceil(longest / SUBSTEP_M)), 1)
    frac = np.arange(pieces) / pieces  # points of each step, its end excluded
    pts = (p[:-1, None, :] + frac[None, :, None] * steps[:, None, :]).reshape(-1, 3)
    pts = np.vstack([pts, p[-1:]])  # (pieces (T - 1) + 1, 3)
    first: tuple[int, str] | None = None
    for o in structures:
        hit = np.flatnonzero(np.asarray(o.signed_distance(pts)) < protection_radius)
        if len(hit):
            k = int(math.ceil(hit[0] / pieces))  # the first sample at or after the point
            if first is None or k < first[0]:
                first = (k, o.name)
    return first


def _circle(start: np.ndarray, n: int, speed: float, rate: float, dt: float) -> np.ndarray:
    """Leader states (n, 6) from ``start`` on, held at ``speed`` and yaw ``rate`` (rad/s),
    level: the sample-and-hold integration of a leader segment (leader module docstring)."""
    x0, y0, psi0, z0 = (float(start[i]) for i in (_X, _Y, _PSI, _Z))
    psi = psi0 + rate * dt * np.arange(n)
    step = speed * dt
    out = np.empty((n, 6))
    out[:, _PSI], out[:, _V], out[:, _Z], out[:, _LAMBDA] = psi, speed, z0, 0.0
    out[0, _X], out[0, _Y] = x0, y0
    out[1:, _X] = x0 + np.cumsum(step * np.sin(psi[:-1]))
    out[1:, _Y] = y0 + np.cumsum(step * np.cos(psi[:-1]))
    return out


def _circumcentre(p: np.ndarray) -> tuple[float, float]:
    """Centre (x, y) (m) of the circle through three points (3, 2)."""
    (ax, ay), (bx, by), (cx, cy) = p
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    a2, b2, c2 = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    ux = (a2 * (by - cy) + b2 * (cy - ay) + c2 * (ay - by)) / d
    uy = (a2 * (cx - bx) + b2 * (ax - cx) + c2 * (bx - ax)) / d
    return float(ux), float(uy)


def _slot_clearance(
    circle: np.ndarray,
    offsets: np.ndarray,
    obstacles: Sequence[Obstacle],
    workspace: Any,
) -> float:
    """Smallest clearance (m) of the formation's slots on the leader's ``circle`` (n, 6)
    (``offsets`` (n, n_uav, 3), eq. 6) from a static obstacle or a workspace side, along
    every step: the signed distance at the samples less half the slot's longest step (the
    signed distance is 1-Lipschitz). Inf when there is nothing to keep clear of."""
    slots = desired_positions(circle, offsets)  # (n, n_uav, 3)
    step = np.zeros(slots.shape[:2])
    if len(slots) > 1:
        step[:-1] = np.linalg.norm(np.diff(slots, axis=0), axis=2)
    half = 0.5 * float(step.max())
    return float(np.min(_static_clearance(slots, obstacles, workspace))) - half


def hold_leader(
    states: np.ndarray,
    dt: float,
    obstacles: Sequence[Obstacle],
    workspace: Any,
    settings: Any,
    offsets: np.ndarray,
) -> tuple[np.ndarray, LeaderHold | None]:
    """The leader's states with the blocked-path rule applied (module docstring).

    Parameters
    ----------
    states
        Leader states ``[x, y, v, psi, z, lambda]`` per sample, shape (T, 6) (m, m, m/s, rad,
        m, m/s): every sample the controller sees.
    dt
        Sample period (s).
    obstacles, workspace
        The course.
    settings
        :class:`~swarmpc.framework.core.settings.MPCSettings` (``blocked_reference``,
        ``hold_yaw_rate_degps``, ``hold_slot_speed_mps``, ``protection_radius``).
    offsets
        The formation's slot offsets per sample (eq. 6, body frame), shape (T, n_uav, 3) (m).

    Returns
    -------
    (ndarray, LeaderHold or None)
        The states (T, 6), the input itself when the path is not blocked or the rule is off,
        and what the rule did (None when the path is not blocked or the rule is off).
    """
    states = np.asarray(states, dtype=float)
    if settings.blocked_reference == "off" or len(states) < 2:
        return states, None
    rp = float(settings.protection_radius)
    pos = states[:, [_X, _Y, _Z]]
    blocked = blocked_sample(pos, obstacles, rp)
    if blocked is None:
        return states, None
    kb, what = blocked
    if not dead_end(pos, kb, obstacles, workspace, rp, float(settings.hold_search_width_m)):
        return states, None
    rate = math.radians(float(settings.hold_yaw_rate_degps))
    off = np.asarray(offsets, dtype=float)
    # the largest horizontal distance of a slot from the leader from each sample on
    reach = np.max(np.linalg.norm(off[:, :, :2], axis=2), axis=1)
    rho_f = np.maximum.accumulate(reach[::-1])[::-1]
    best: tuple[float, int, float, np.ndarray, float, float] | None = None
    radius = speed = 0.0
    for kh in range(kb - 1, -1, -1):
        radius = float(rho_f[kh]) + float(settings.hold_slot_speed_mps) / rate
        speed = rate * radius
        for sign in (1.0, -1.0):  # right first: it wins a tie
            circ = _circle(states[kh], len(states) - kh, speed, sign * rate, dt)
            clear = _slot_clearance(circ, off[kh:], obstacles, workspace)
            if clear >= rp and (best is None or clear > best[0]):
                best = (clear, kh, sign, circ, radius, speed)
        if best is not None:
            break
    t_blocked = float(kb * dt)
    if best is None:
        return states, LeaderHold(t_blocked, what, None, None, radius, speed, None, None)
    clear, kh, sign, circ, radius, speed = best
    # the centre of the circle through the first three samples (the samples of the
    # integrated circle lie on one circle)
    centre = (*_circumcentre(circ[:3, [_X, _Y]]), float(states[kh, _Z]))
    out = states.copy()
    out[kh:] = circ
    hold = LeaderHold(
        t_blocked_s=t_blocked,
        blocked_by=what,
        t_hold_s=float(kh * dt),
        turn="right" if sign > 0 else "left",
        radius_m=float(radius),
        speed_mps=float(speed),
        centre_m=centre,
        clearance_m=float(clear),
    )
    return out, hold


def leader_states(scenario: Any, n: int) -> tuple[np.ndarray, np.ndarray, LeaderHold | None]:
    """The first ``n`` leader states of ``scenario`` with the blocked-path rule applied.

    Parameters
    ----------
    scenario
        A :class:`swarmpc.framework.io.scenario.Scenario`.
    n
        Samples (>= 1): every sample the controller sees (the closed loop passes the mission's
        samples and the reference rows beyond them).

    Returns
    -------
    (ndarray, ndarray, LeaderHold or None)
        States ``[x, y, v, psi, z, lambda]`` (n, 6), the formation's slot offsets (n, n_uav,
        3) (m, eq. 6) and what the rule did (:func:`hold_leader`).
    """
    sc = scenario
    offsets = sc.formation.offsets_over(sc.dt * np.arange(n))  # (n, n_uav, 3)
    workspace = getattr(sc, "workspace", None)
    states, hold = hold_leader(sc.leader.states(n), sc.dt, sc.obstacles, workspace, sc.mpc, offsets)
    return states, offsets, hold

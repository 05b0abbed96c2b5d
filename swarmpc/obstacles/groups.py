"""Groups of touching obstacles: one avoidance decision for boxes and walls that (nearly) touch.

The paper decides the avoidance terms of each obstacle on its own (eqs. 12-18, the leap /
bypass choice of eq. 16). For obstacles that touch or nearly touch that is wrong: the leap
term of a low block lifts a UAV into the tall block beside it, the bypass barrier of one
piece of a wall built from boxes pushes the UAV into the next piece, and a hole between boxes
(a window built from four boxes) is never flown through because every box around it switches
its own terms on. This module groups such obstacles and decides their terms together; the
hard clearance rows (one per obstacle, unchanged) keep the UAV clear of every member.

The rule
--------
Two static boxes or walls belong to one group when their surfaces are closer than
``2 R^p`` (the gap a UAV cannot pass), transitively (:func:`group_obstacles`; the distance is
FCL's between their solid pieces). Every other obstacle (the paper's spheres, cylinders and
hemispheres, plugin kinds, moving obstacles) is a group of its own and keeps its own rules.
For a group of two or more, at time k (:meth:`ObstacleGroups.group_activation`):

1. every member decides on its own; when none switches a term on, that stands;
2. **passage**: the 3-D velocity ray is followed through the group (sampled every ``h =
   min(0.25, R^p / 8)`` m within the group's bounding sphere, using the members' exact
   signed distances, which are 1-Lipschitz). When it keeps ``R^p + OPENING_MARGIN`` from
   every member (certified: the smallest sample minus ``h / 2``), or passes between members
   with less but within reach of a point of the plane across the ray that keeps that
   clearance and is joined to the ray by a free straight path (a hole that admits the UAV,
   off-centre), the group is passed: mode ``"opening"`` for every member, no leap term and
   no bypass barrier (a wall's own ``"opening"`` activation, with its z term, is kept);
3. **blocked** otherwise: ONE decision for the whole group, :func:`~swarmpc.obstacles.wall.
   segment_avoidance` on the group's envelope (:func:`group_envelope`: the group as the UAV
   sees it, a slab across its horizontal velocity as wide as the members' silhouette and as
   thick as their depth, from the lowest base to the highest top): leap over the highest
   top + R^p, or bypass round the nearer side of the silhouette, chosen by eq. 16 read for a
   slab. The term is carried by the member the ray comes closest to; the others report mode
   ``"group"`` without terms.

4. **reference rule** (walls, and groups of two or more): when the decision of steps 1-3
   (or a wall's own) switches a leap or bypass term on, but the UAV's reference positions
   from sample k on (the formation slot over the next ``2 d^d / step_reach`` samples:
   :func:`swarmpc.framework.control.uav_controller.reference_rows`), followed as a polyline, reach
   the structure and keep ``R^p + OPENING_MARGIN`` from every member there (certified on
   samples ``h`` apart as in step 2), the structure is passed where the formation schedule
   puts the slot: mode ``"opening"`` for every member, no terms. A formation changing into
   a column in front of a wall with a window then follows its slot through the window
   instead of leaping the wall because its velocity ray, during the merge, points at the
   solid part. Lone boxes keep their own rules (no opening to find).

Wiring
------
The MPC decides the terms in :meth:`swarmpc.framework.control.uav_controller.UAVController._decide`
with ``[o.activation_at(x0, t, s) for o in self.obstacles]``. :class:`ObstacleGroups` is the
drop-in: build it once from the controller's obstacles and the protection radius and call
:meth:`ObstacleGroups.activations_at` with the same arguments; the result is one activation
per obstacle, in order (singletons get exactly their own ``activation_at``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core.geometry import velocity_vector
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.protocols import Activation, Obstacle
from swarmpc.obstacles.box import Box
from swarmpc.obstacles.fcl_geometry import collision_objects
from swarmpc.obstacles.wall import OPENING_MARGIN, SegmentEnvelope, Wall, segment_avoidance

#: obstacle classes that are grouped (every other kind keeps the paper's own rules)
GROUPABLE: tuple[type[Obstacle], ...] = (Box, Wall)
#: largest number of samples of the velocity ray through one group
MAX_RAY_SAMPLES = 4000


def _footprint(o: Obstacle) -> np.ndarray:
    """Footprint corners (4, 2) (m) of a box or wall."""
    if isinstance(o, Box):
        return o.corners()
    assert isinstance(o, Wall)
    env = o.envelope()
    ht = env.half_thickness
    out = []
    for a, b in ((0.0, -ht), (env.length, -ht), (env.length, ht), (0.0, ht)):
        px, py = env.point(a)
        out.append((px - b * env.uy, py + b * env.ux))
    return np.array(out)


def _bounds(o: Obstacle) -> tuple[np.ndarray, float, float, float]:
    """Bounding circle (centre (2,), radius) of the footprint, and the base and top (m)."""
    corners = _footprint(o)
    c = corners.mean(axis=0)
    r = float(np.max(np.linalg.norm(corners - c, axis=1)))
    return c, r, float(o.z_min), float(o.top)  # type: ignore[attr-defined]


def obstacle_gap(first: Obstacle, second: Obstacle) -> float:
    """Distance (m) between the surfaces of two obstacles, 0 when they touch or overlap:
    the smallest FCL distance between their solid pieces."""
    fcl = require("fcl")
    best = math.inf
    request = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=False)
    for a in collision_objects(first):
        for b in collision_objects(second):
            d = float(fcl.distance(a, b, request, fcl.DistanceResult()))
            best = min(best, max(d, 0.0))
    return best


def group_obstacles(
    obstacles: Sequence[Obstacle], protection_radius: float, gap: float | None = None
) -> tuple[tuple[int, ...], ...]:
    """Groups (indices into ``obstacles``, ascending) of static boxes and walls whose surfaces
    are closer than ``gap`` (m, default 2 R^p), transitively; every other obstacle is a group
    of its own. Groups are ordered by their first index.

    Parameters
    ----------
    obstacles
        The obstacles of one controller.
    protection_radius
        R^p (m).
    gap
        Surface distance (m) below which two obstacles are grouped; default ``2 R^p``.
    """
    threshold = 2.0 * float(protection_radius) if gap is None else float(gap)
    parent = list(range(len(obstacles)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    idx = [i for i, o in enumerate(obstacles) if isinstance(o, GROUPABLE) and not o.moving]
    bounds = {i: _bounds(obstacles[i]) for i in idx}
    for n, i in enumerate(idx):
        ci, ri, lo_i, hi_i = bounds[i]
        for j in idx[n + 1 :]:
            cj, rj, lo_j, hi_j = bounds[j]
            lower = max(float(np.linalg.norm(ci - cj)) - ri - rj, lo_j - hi_i, lo_i - hi_j)
            if lower >= threshold or root(i) == root(j):
                continue
            if obstacle_gap(obstacles[i], obstacles[j]) < threshold:
                parent[root(j)] = root(i)
    groups: dict[int, list[int]] = {}
    for i in range(len(obstacles)):
        groups.setdefault(root(i), []).append(i)
    return tuple(sorted((tuple(g) for g in groups.values()), key=lambda g: g[0]))


def group_envelope(
    members: Sequence[Obstacle], heading: np.ndarray | None = None
) -> SegmentEnvelope:
    """The slab round a group, from the lowest base to the highest top.

    Parameters
    ----------
    members
        Boxes and walls.
    heading
        Horizontal direction (2,) the UAV flies in: the slab's centre line is then across it
        (the group as the UAV sees it: its silhouette's width along the centre line, its depth
        along ``heading`` as the thickness). Default (or a zero vector): along the principal
        axis of the members' footprint corners.
    """
    pts = np.concatenate([_footprint(o) for o in members])
    mean = pts.mean(axis=0)
    h = None if heading is None else np.asarray(heading, dtype=float)
    if h is not None and float(np.linalg.norm(h)) > 1e-9:
        h = h / np.linalg.norm(h)
        u = np.array([h[1], -h[0]])
    else:
        w, vecs = np.linalg.eigh(np.cov((pts - mean).T))
        u = vecs[:, int(np.argmax(w))]
    n = np.array([-u[1], u[0]])
    a = (pts - mean) @ u
    b = (pts - mean) @ n
    b_mid = 0.5 * (b.min() + b.max())
    origin = mean + a.min() * u + b_mid * n
    return SegmentEnvelope(
        x0=float(origin[0]),
        y0=float(origin[1]),
        ux=float(u[0]),
        uy=float(u[1]),
        length=max(float(a.max() - a.min()), 1e-9),
        half_thickness=0.5 * float(b.max() - b.min()),
        z_min=min(float(o.z_min) for o in members),  # type: ignore[attr-defined]
        z_max=max(float(o.top) for o in members),  # type: ignore[attr-defined]
    )


@dataclasses.dataclass(frozen=True)
class _Group:
    members: tuple[int, ...]
    envelope: SegmentEnvelope | None
    centre: np.ndarray  # bounding sphere (3,), m
    radius: float


class ObstacleGroups:
    """The groups of one controller's obstacles and their joint activations (module
    docstring).

    Parameters
    ----------
    obstacles
        The obstacles, in the controller's order.
    protection_radius
        R^p (m): grouping gap 2 R^p.
    gap
        Grouping gap (m) instead of 2 R^p.
    """

    def __init__(
        self, obstacles: Sequence[Obstacle], protection_radius: float, gap: float | None = None
    ) -> None:
        self.obstacles = tuple(obstacles)
        self.groups = group_obstacles(self.obstacles, protection_radius, gap)
        self._groups = []
        for g in self.groups:
            members = [self.obstacles[i] for i in g]
            if len(g) == 1:
                o = members[0]
                centre, radius = np.zeros(3), 0.0
                if isinstance(o, Wall):  # for the reference rule (step 4)
                    c, r, z_lo, z_hi = _bounds(o)
                    centre = np.array([c[0], c[1], 0.5 * (z_lo + z_hi)])
                    radius = float(math.hypot(r, 0.5 * (z_hi - z_lo)))
                self._groups.append(_Group(g, None, centre, radius))
                continue
            env = group_envelope(members)
            corners = np.concatenate([_footprint(o) for o in members])
            zc = 0.5 * (env.z_min + env.z_max)
            centre = np.array([*corners.mean(axis=0), zc])
            radius = float(
                np.sqrt(
                    np.max(np.sum((corners - centre[:2]) ** 2, axis=1))
                    + (0.5 * (env.z_max - env.z_min)) ** 2
                )
            )
            self._groups.append(_Group(g, env, centre, radius))

    def group_of(self, index: int) -> tuple[int, ...]:
        """The group holding obstacle ``index``."""
        return next(g for g in self.groups if index in g)

    def activations_at(
        self,
        state: np.ndarray,
        t: float,
        settings: Any,
        reference: np.ndarray | None = None,
    ) -> list[Activation]:
        """One activation per obstacle, in order: ``activation_at`` of each singleton, the
        joint decision of each group (static obstacles only are grouped), then the
        reference rule (step 4 of the module docstring) when ``reference`` is given.

        Parameters
        ----------
        state
            UAV kinematic state ``[x, y, v_h, psi, z, v_z]`` (m, m, m/s, rad, m, m/s) at time k.
        t
            Time (s) of sample k (where moving obstacles are).
        settings
            :class:`swarmpc.framework.core.settings.MPCSettings`.
        reference
            The UAV's reference positions from sample k on, shape (m, 3) (m), or None.
        """
        out: list[Activation | None] = [None] * len(self.obstacles)
        for g in self._groups:
            if g.envelope is None:
                i = g.members[0]
                out[i] = self.obstacles[i].activation_at(state, t, settings)
            else:
                for i, act in zip(g.members, self._joint(g, state, settings), strict=True):
                    out[i] = act
            if reference is not None and g.radius > 0.0:
                acts = [out[i] for i in g.members]
                if any(a.xy_term is not None or a.z_term is not None for a in acts):
                    members = [self.obstacles[i] for i in g.members]
                    if self.reference_passes(g, members, reference, settings):
                        for i, a in zip(g.members, acts, strict=True):
                            out[i] = Activation(
                                within_detection=a.within_detection,
                                ray_distance=a.ray_distance,
                                mode="opening",
                            )
        return out  # type: ignore[return-value]

    def reference_passes(
        self, g: _Group, members: Sequence[Obstacle], reference: np.ndarray, settings: Any
    ) -> bool:
        """Whether the reference polyline reaches the structure and keeps ``R^p +
        OPENING_MARGIN`` from every member there (certified on samples ``h = min(0.25,
        R^p / 8)`` m apart: the smallest signed distance minus ``h / 2``)."""
        ref = np.asarray(reference, dtype=float)
        if ref.ndim != 2 or ref.shape[0] < 2 or not np.all(np.isfinite(ref)):
            return False
        rp = float(settings.protection_radius)
        target = rp + OPENING_MARGIN
        h = min(0.25, rp / 8.0)
        seg = np.diff(ref, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        pts = [ref[:1]]
        for a, d, L in zip(ref[:-1], seg, lengths, strict=True):
            n = max(int(math.ceil(L / h)), 1)
            pts.append(a + (np.arange(1, n + 1) / n)[:, None] * d)
        p = np.concatenate(pts)
        # samples farther than radius + target + h from the bounding sphere's centre keep
        # more than target + h from every member, and so does the polyline within h / 2
        near = np.linalg.norm(p - g.centre, axis=1) <= g.radius + target + h
        if not np.any(near):
            return False  # the reference does not reach the structure: nothing to decide
        f, _ = self._union_sd(members, p[near])  # consecutive samples are <= h apart
        return bool(f.min() - 0.5 * h >= target)

    def group_activation(self, members: Sequence[int], state: np.ndarray, settings: Any):
        """The joint activations (one per member, in order) of the group ``members``."""
        g = next(x for x in self._groups if x.members == tuple(members))
        if g.envelope is None:
            return [self.obstacles[g.members[0]].activation(state, settings)]
        return self._joint(g, state, settings)

    # --- internals ----------------------------------------------------------------------

    def _union_sd(self, members: Sequence[Obstacle], pts: np.ndarray) -> tuple[np.ndarray, ...]:
        """Smallest signed distance (m) of points (m, 3) to the members, and which member."""
        d = np.stack([o.signed_distance(pts) for o in members])
        return d.min(axis=0), d.argmin(axis=0)

    def _passage(
        self, g: _Group, members: Sequence[Obstacle], state: np.ndarray, settings: Any
    ) -> tuple[bool, np.ndarray, int]:
        """Whether the velocity ray passes the group (step 2 of the rule), the ray's point of
        smallest clearance (3,) and the member nearest to it."""
        x, y, v, psi, z, lam = (float(s) for s in state[:6])
        p = np.array([x, y, z])
        rp = float(settings.protection_radius)
        target = rp + OPENING_MARGIN
        vel = velocity_vector(v, psi, lam)
        speed = float(np.linalg.norm(vel))
        sd0, who0 = self._union_sd(members, p[None])
        if speed < 1e-9:
            return False, p, int(who0[0])
        e = vel / speed
        # the ray inside the group's bounding sphere, inflated by the clearance sought
        w = p - g.centre
        bq = float(w @ e)
        disc = bq * bq - (float(w @ w) - (g.radius + target) ** 2)
        if disc <= 0.0 or -bq + math.sqrt(disc) < 0.0:
            return True, p, int(who0[0])
        t0 = max(-bq - math.sqrt(disc), 0.0)
        t1 = -bq + math.sqrt(disc)
        h = min(0.25, rp / 8.0)
        n = min(int(math.ceil((t1 - t0) / h)) + 1, MAX_RAY_SAMPLES)
        ts = np.linspace(t0, t1, max(n, 2))
        h = float(ts[1] - ts[0])
        pts = p + ts[:, None] * e
        f, who = self._union_sd(members, pts)
        j = int(np.argmin(f))
        q, c_min, near = pts[j], float(f[j]), int(who[j])
        if c_min - 0.5 * h >= target:
            return True, q, near
        if c_min <= 0.5 * h:
            return False, q, near
        # between members with less than the clearance sought: is there room across the ray?
        helper = np.array([0.0, 0.0, 1.0]) if abs(e[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(e, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(e, e1)
        angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
        for scale in (1.0, 1.5, 2.0, 3.0):
            r = scale * (target - c_min)
            cand = q + r * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
            fc, _ = self._union_sd(members, cand)
            for k in np.flatnonzero(fc >= target):
                m = int(math.ceil(r / h)) + 1
                seg = q + np.linspace(0.0, 1.0, m)[:, None] * (cand[k] - q)
                if float(self._union_sd(members, seg)[0].min()) > 0.5 * h:
                    return True, q, near
        return False, q, near

    def _joint(self, g: _Group, state: np.ndarray, settings: Any) -> list[Activation]:
        members = [self.obstacles[i] for i in g.members]
        acts = [o.activation(state, settings) for o in members]
        if not any(a.detected for a in acts):
            return acts
        free, q, near = self._passage(g, members, state, settings)
        if free:
            return [
                a
                if a.mode == "opening"
                else Activation(
                    within_detection=a.within_detection, ray_distance=a.ray_distance, mode="opening"
                )
                for a in acts
            ]
        v, psi = float(state[2]), float(state[3])
        env = group_envelope(members, np.array([v * math.sin(psi), v * math.cos(psi)]))
        a_ref, _ = env.local(float(q[0]), float(q[1]))
        x, y = float(state[0]), float(state[1])
        over = any(
            (o.above_footprint(x, y) if isinstance(o, Box) else o.envelope().above_footprint(x, y))
            for o in members
        )
        joint = segment_avoidance(
            env, state, a_ref, settings, ray_distance=acts[near].ray_distance, above_footprint=over
        )
        return [
            joint
            if k == near
            else Activation(
                within_detection=a.within_detection, ray_distance=a.ray_distance, mode="group"
            )
            for k, a in enumerate(acts)
        ]

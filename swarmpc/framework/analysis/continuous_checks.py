"""The checks of a flight along each step's segment: clearance to the obstacles (FCL continuous
collision and certified sub-sampling) and the separation of every pair (closed form, FCL
cross-check). The methods and their bounds are the docstring of
:mod:`swarmpc.framework.analysis.verify` ("The motion between samples")."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from swarmpc.framework.analysis.certificate import CLEARANCE_TOL, Check
from swarmpc.framework.analysis.sampled_checks import (
    Flight,
    at_text,
    contract_tolerance,
    contract_tolerance_detail,
    in_frame,
    uav_pairs,
    where_of,
)
from swarmpc.framework.core.lazy import require
from swarmpc.obstacles.fcl_geometry import collision_objects, fcl_signed_distance

#: equal sub-steps of each step's segment in continuous method 2
SUBSTEPS = 10
#: extra signed-distance evaluations per segment when refining its minimum
REFINE_BUDGET = 64
#: accuracy (m) to which the minimum clearance along a segment is located
MIN_GAP = 1e-3


def is_convex(obstacle: Any) -> bool:
    """The obstacle declares a convex solid (``Obstacle.convex``: its signed distance is a
    convex function along a line); False when it does not say (a plugin, a wall with
    openings)."""
    return bool(getattr(obstacle, "convex", False))


def interval_bounds(s: np.ndarray, f: np.ndarray, length: float, convex: bool) -> np.ndarray:
    """Lower bounds of the signed distance on each interval [s_j, s_j+1] of a segment.

    ``s`` (m,) sorted parameters in [0, 1], ``f`` (m,) signed distances there (m), ``length``
    the segment length (m). 1-Lipschitz: (f_j + f_j+1 - h_j) / 2; convex: also the secants of
    the neighbouring intervals extended over it. Shape (m - 1,).
    """
    h = np.diff(s) * length
    lb = np.minimum(np.minimum(f[:-1], f[1:]), 0.5 * (f[:-1] + f[1:] - h))
    if convex and len(s) > 2:
        ds = np.diff(s)
        slope = np.diff(f) / np.where(ds > 0, ds, np.inf)
        left = f[1:-1] + np.minimum(0.0, slope[:-1] * ds[1:])  # secant j-1..j over [j, j+1]
        right = f[1:-1] - np.maximum(0.0, slope[1:] * ds[:-1])  # secant j+1..j+2 over [j, j+1]
        lb[1:] = np.maximum(lb[1:], left)
        lb[:-1] = np.maximum(lb[:-1], right)
    return lb


def search_segment(
    obstacle: Any, p0: np.ndarray, p1: np.ndarray, s: np.ndarray, convex: bool
) -> tuple[float, float, float]:
    """Minimum FCL signed distance along p(s) = p0 + s (p1 - p0) over s in [s[0], s[-1]].

    Evaluates at ``s``, then bisects the interval of lowest lower bound (at most
    REFINE_BUDGET times) until a penetration deeper than CLEARANCE_TOL is found, or the lower
    bound is within MIN_GAP of the smallest value found and above -CLEARANCE_TOL (the minimum
    is located to MIN_GAP and certified).

    Returns
    -------
    tuple of float
        (smallest value found (m), its parameter s, certified lower bound (m)).
    """
    d = p1 - p0
    length = float(np.linalg.norm(d))
    s = np.asarray(s, dtype=float)
    f = fcl_signed_distance(obstacle, p0 + s[:, None] * d)
    for _ in range(REFINE_BUDGET):
        lb = interval_bounds(s, f, length, convex)
        j = int(np.argmin(lb))
        if f.min() < -CLEARANCE_TOL or lb[j] >= max(f.min() - MIN_GAP, -CLEARANCE_TOL):
            break
        if (s[j + 1] - s[j]) * length <= CLEARANCE_TOL:
            break
        sm = 0.5 * (s[j] + s[j + 1])
        fm = fcl_signed_distance(obstacle, (p0 + sm * d)[None])[0]
        s, f = np.insert(s, j + 1, sm), np.insert(f, j + 1, fm)
    lb = interval_bounds(s, f, length, convex)
    q = int(np.argmin(f))
    return float(f[q]), float(s[q]), float(lb.min()) if len(lb) else float(f[q])


def ccd_contact(fcl: Any, obstacle: Any, p0: np.ndarray, p1: np.ndarray) -> float | None:
    """``fcl.continuousCollide`` of a point moving p0 -> p1: first contact s in [0, 1] or None.

    A solid cut by its base plane (``Obstacle.fcl_base``: a hemisphere) has the segment
    clipped to z >= z_base first (see the verify module docstring); an
    obstacle of several FCL pieces gives the earliest contact with any of them.
    """
    s_lo, s_hi = 0.0, 1.0
    base = obstacle.fcl_base()
    if base is not None:
        zb, z0, z1 = float(base[0]), float(p0[2]), float(p1[2])
        if z0 < zb and z1 < zb:
            return None
        if z0 < zb:
            s_lo = (zb - z0) / (z1 - z0)
        elif z1 < zb:
            s_hi = (zb - z0) / (z1 - z0)
    a, b = p0 + s_lo * (p1 - p0), p0 + s_hi * (p1 - p0)
    first = None
    for obj in collision_objects(obstacle):  # several pieces (a wall): the earliest contact
        probe = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(a))
        result = fcl.ContinuousCollisionResult()
        fcl.continuousCollide(
            probe,
            fcl.Transform(b),
            obj,
            obj.getTransform(),
            fcl.ContinuousCollisionRequest(),
            result,
        )
        if result.is_collide:
            tc = float(result.time_of_contact)
            first = tc if first is None else min(first, tc)
    if first is None:
        return None
    return s_lo + first * (s_hi - s_lo)


@dataclasses.dataclass
class _Continuous:
    """Running figures of the continuous obstacle check."""

    worst: float = math.inf
    where: dict = dataclasses.field(default_factory=dict)
    lower_bound: float = math.inf
    lower_where: dict = dataclasses.field(default_factory=dict)
    subsample_collisions: int = 0
    segments_searched: int = 0
    ccd_segments: int = 0
    ccd_contacts: int = 0
    ccd_collisions: int = 0
    ccd_first: dict | None = None
    by_obstacle: dict = dataclasses.field(default_factory=dict)
    lower_by_obstacle: dict = dataclasses.field(default_factory=dict)
    #: (k, UAV, obstacle) of every step whose segment goes deeper than CLEARANCE_TOL inside
    #: the obstacle, found by either method
    penetrating: set = dataclasses.field(default_factory=set)


def _t_within(fl: Flight, k: int, s: float) -> float:
    return float(fl.times[k] + s * (fl.times[k + 1] - fl.times[k]))


def _subsample_obstacle(
    acc: _Continuous, fl: Flight, o: Any, sd: np.ndarray, grid: np.ndarray
) -> None:
    """Method 2 on every segment of one obstacle that can hold the minimum or a penetration."""
    pos = in_frame(o, fl.pos, fl.times)
    P0, P1 = pos[:-1], pos[1:]
    L = np.linalg.norm(P1 - P0, axis=-1)
    lb = np.minimum(np.minimum(sd[:-1], sd[1:]), 0.5 * (sd[:-1] + sd[1:] - L))  # (K, n)
    threshold = max(float(sd.min()), -CLEARANCE_TOL)
    convex = is_convex(o)
    acc.by_obstacle[o.name] = float(sd.min())
    for k, i in np.argwhere(lb < threshold):
        fmin, smin, lb[k, i] = search_segment(o, P0[k, i], P1[k, i], grid, convex)
        acc.segments_searched += 1
        acc.subsample_collisions += int(fmin < -CLEARANCE_TOL)
        _record_minimum(acc, fl, o, int(k), int(i), fmin, smin)
    k, i = np.unravel_index(int(np.argmin(lb)), lb.shape)
    acc.lower_by_obstacle[o.name] = float(lb[k, i])
    if lb[k, i] < acc.lower_bound:
        acc.lower_bound = float(lb[k, i])
        acc.lower_where = {"step_t": float(fl.times[k]), "uav": fl.names[i], "obstacle": o.name}


def _record_minimum(
    acc: _Continuous, fl: Flight, o: Any, k: int, i: int, fmin: float, smin: float
) -> None:
    """Fold the smallest clearance ``fmin`` (m) found at parameter ``smin`` of UAV ``i``'s step
    ``k`` into the running figures (minimum, per obstacle, penetrating steps)."""
    acc.by_obstacle[o.name] = min(acc.by_obstacle[o.name], fmin)
    if fmin < -CLEARANCE_TOL:
        acc.penetrating.add((k, i, o.name))
    if fmin < acc.worst:
        acc.worst = fmin
        acc.where = {
            "t": _t_within(fl, k, smin),
            "uav": fl.names[i],
            "obstacle": o.name,
            "step_t": float(fl.times[k]),
            "states": fl.label,
        }


def _ccd_obstacle(fcl: Any, acc: _Continuous, fl: Flight, o: Any, sd: np.ndarray) -> None:
    """Method 1 on the segments of one obstacle that can touch it (broad phase: end-point
    Lipschitz bound <= CLEARANCE_TOL); contacts are confirmed by the FCL distance."""
    convex = is_convex(o)
    pos = in_frame(o, fl.pos, fl.times)
    L = np.linalg.norm(pos[1:] - pos[:-1], axis=-1)
    near = 0.5 * (sd[:-1] + sd[1:] - L) <= CLEARANCE_TOL  # (K, n)
    acc.ccd_segments += int(near.sum())
    for k, i in np.argwhere(near):
        p0, p1 = pos[k, i], pos[k + 1, i]
        sc = ccd_contact(fcl, o, p0, p1)
        if sc is None:
            continue
        acc.ccd_contacts += 1
        grid = sc + (1.0 - sc) * np.linspace(0.0, 1.0, SUBSTEPS + 1)
        fmin, smin, _ = search_segment(o, p0, p1, grid, convex)
        _record_minimum(acc, fl, o, int(k), int(i), fmin, smin)
        if fmin < -CLEARANCE_TOL:
            acc.ccd_collisions += 1
            if acc.ccd_first is None:
                acc.ccd_first = {
                    "t": _t_within(fl, k, sc),
                    "uav": fl.names[i],
                    "obstacle": o.name,
                    "depth_m": -fmin,
                }


def check_clearance_continuous(scenario: Any, fl: Flight, sd: np.ndarray) -> Check:
    """Clearance along every step's segment: FCL continuous collision and sub-sampling."""
    obs = scenario.obstacles
    if not len(obs) or fl.pos.shape[0] < 2:
        empty = {"penetrating_steps": 0, "deepest_penetration_m": 0.0, "by_obstacle_m": {}}
        return Check("clearance_continuous", True, "nothing to check", None, {}, empty)
    fcl = require("fcl")
    acc = _Continuous()
    j, k, i = np.unravel_index(int(np.argmin(sd)), sd.shape)  # a sample is on a segment too
    acc.worst = float(sd[j, k, i])
    acc.where = where_of(fl.times, fl.names, k, i, obstacle=obs[j].name, states=fl.label)
    grid = np.linspace(0.0, 1.0, SUBSTEPS + 1)
    for j, o in enumerate(obs):
        _subsample_obstacle(acc, fl, o, sd[j], grid)
        _ccd_obstacle(fcl, acc, fl, o, sd[j])
    certified = acc.lower_bound >= -CLEARANCE_TOL
    n_through = len(acc.penetrating)
    passed = n_through == 0 and certified
    worst = acc.worst
    deepest = max(0.0, -worst) if n_through else 0.0
    summary = (
        f"min {worst + 0.0:.3f} m{at_text(acc.where)}, certified >= {acc.lower_bound:.2g} m; "
        f"{n_through} steps through an obstacle (deepest {deepest:.3f} m); "
        f"FCL CCD: {acc.ccd_collisions} penetrations, "
        f"{acc.ccd_contacts - acc.ccd_collisions} touches"
    )
    if acc.ccd_first is not None:
        summary += f", first{at_text(acc.ccd_first)}"
    detail = {
        "unit": "m",
        "tolerance": CLEARANCE_TOL,
        "motion": "straight segment p(k) -> p(k+1) (exact for eq. 3)",
        "substeps": SUBSTEPS,
        "penetrating_steps": n_through,
        "deepest_penetration_m": deepest,
        "certified_lower_bound_m": acc.lower_bound,
        "lower_bound_where": acc.lower_where,
        "segments_subsampled": acc.segments_searched,
        "subsample_collisions": acc.subsample_collisions,
        "ccd_segments": acc.ccd_segments,
        "ccd_contacts": acc.ccd_contacts,
        "ccd_collisions": acc.ccd_collisions,
        "ccd_touches": acc.ccd_contacts - acc.ccd_collisions,
        "ccd_first_collision": acc.ccd_first,
        "by_obstacle_m": acc.by_obstacle,
        "lower_bound_by_obstacle_m": acc.lower_by_obstacle,
    }
    return Check("clearance_continuous", bool(passed), summary, worst, acc.where, detail)


def closest_approach(r0: np.ndarray, r1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum over s in [0, 1] of |r0 + s (r1 - r0)| (relative position moving linearly).

    ``r0``, ``r1`` (..., 3): relative positions of two UAVs at the two ends of a step (both
    move linearly, so their difference does too). Closed form: s* = clip(-r0.d / |d|^2, 0, 1)
    with d = r1 - r0. Returns (distances (...), s* (...)).
    """
    d = r1 - r0
    dd = np.einsum("...i,...i->...", d, d)
    s = np.clip(-np.einsum("...i,...i->...", r0, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    s = np.where(dd > 0, s, 0.0)
    return np.linalg.norm(r0 + s[..., None] * d, axis=-1), s


def _pair_ccd_contacts(fcl: Any, fl: Flight, radius: float, steps: np.ndarray) -> np.ndarray:
    """Per step (k, pair) of ``steps``: whether ``fcl.continuousCollide`` finds UAV b inside
    the sphere of ``radius`` around UAV a, both translating (bool, (len(steps),))."""
    a, b = uav_pairs(fl.pos.shape[1])
    req = fcl.ContinuousCollisionRequest()
    hits = np.zeros(len(steps), dtype=bool)
    for q, (k, p) in enumerate(steps):
        i, j = a[p], b[p]
        ball = fcl.CollisionObject(fcl.Sphere(radius), fcl.Transform(fl.pos[k, i]))
        point = fcl.CollisionObject(fcl.Sphere(0.0), fcl.Transform(fl.pos[k, j]))
        res = fcl.ContinuousCollisionResult()
        fcl.continuousCollide(
            ball,
            fcl.Transform(fl.pos[k + 1, i]),
            point,
            fcl.Transform(fl.pos[k + 1, j]),
            req,
            res,
        )
        hits[q] = bool(res.is_collide)
    return hits


def check_separation_continuous(scenario: Any, fl: Flight) -> Check:
    """Closed-form minimum distance of every pair along every step (>= 2 R^p)."""
    rp = float(scenario.mpc.protection_radius)
    need = 2.0 * rp
    a, b = uav_pairs(fl.pos.shape[1])
    if not len(a) or fl.pos.shape[0] < 2:
        return Check("separation_continuous", True, "nothing to check", None, {}, {})
    r = fl.pos[:, a] - fl.pos[:, b]  # (K + 1, pairs, 3)
    dmin, s = closest_approach(r[:-1], r[1:])  # (K, pairs)
    k, p = np.unravel_index(int(np.argmin(dmin)), dmin.shape)
    worst = float(dmin[k, p])
    where = {
        "t": _t_within(fl, k, float(s[k, p])),
        "uav": fl.names[a[p]],
        "other": fl.names[b[p]],
        "states": fl.label,
    }
    # step k -> k + 1 with the tolerance of its end sample (the rule of separation_sampled)
    tol = contract_tolerance(scenario, fl.pos.shape[0])[1:, None]
    bad = dmin < need - tol
    n_bad = int(np.sum(bad))
    near = np.argwhere(dmin < need)  # broad phase: a contact needs dmin < 2 R^p
    hit = _pair_ccd_contacts(require("fcl"), fl, need, near)
    ccd = int(np.sum(hit))
    must = bad[near[:, 0], near[:, 1]]
    touches = int(np.sum(hit & ~must))  # FCL contacts within the tolerance
    summary = (
        f"min {worst:.3f} m (2 R^p = {need:g} m){at_text(where)}; {n_bad} below 2 R^p "
        f"(FCL CCD: {ccd - touches} contacts, {touches} touches within the tolerance)"
    )
    detail = {
        "unit": "m",
        "required_m": need,
        "steps_below": n_bad,
        "tolerance_m": contract_tolerance_detail(scenario),
        "fcl_ccd_steps": len(near),
        "fcl_ccd_contacts": ccd,
        "fcl_ccd_touches": touches,
        "fcl_agrees": bool(np.all(hit[must])),
    }
    return Check("separation_continuous", n_bad == 0, summary, worst, where, detail)

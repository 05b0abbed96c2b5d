"""The checks of a flight at its samples: Table 5, clearance, protection zones, separation and
the workspace bounds (:mod:`swarmpc.framework.analysis.verify` says what each measures), and
the :class:`Flight` that every state check reads."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from swarmpc.framework.analysis.certificate import CLEARANCE_TOL, METRICS_TOL, TABLE5_TOL, Check
from swarmpc.framework.analysis.metrics import intrusion_growth, table5_violations
from swarmpc.framework.mission.workspace import KEYS, UNBOUNDED
from swarmpc.obstacles.fcl_geometry import fcl_signed_distance


@dataclasses.dataclass(frozen=True)
class Flight:
    """What the state checks read: one flight (recorded or re-simulated)."""

    label: str
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    pos: np.ndarray  # (K + 1, n, 3)
    names: tuple[str, ...]


def check_table5(scenario: Any, fl: Flight) -> Check:
    """Table 5 bounds and rate limits (eq. 5) on the states of one flight."""
    model, dt = scenario.model, scenario.dt
    counts = table5_violations(fl.states, model, dt, TABLE5_TOL, fl.controls)
    worst, where = None, {}
    if fl.controls.shape[0]:
        g = model.step_rows(fl.states[:-1], fl.states[1:], fl.controls, dt)  # (K, n, rows)
        k, i, r = np.unravel_index(int(np.argmax(g)), g.shape)
        worst = float(g[k, i, r])
        row_names = tuple(model.constraint_row_names) or tuple(
            f"row {q}" for q in range(g.shape[2])
        )
        where = where_of(fl.times, fl.names, k + 1, i, constraint=row_names[r], states=fl.label)
    passed = counts["total"] == 0 and (worst is None or worst <= TABLE5_TOL)
    viol = {k: v for k, v in counts.items() if k != "total" and v}
    summary = f"{counts['total']} violations" + (f" ({_counts(viol)})" if viol else "")
    if worst is not None:
        summary += f"; max row g = {worst:.2g} (g <= 0){at_text(where)}"
    detail = {"tolerance": TABLE5_TOL, "violations": counts, "unit": "row unit (m/s, m/s^2, rad)"}
    return Check("table5", bool(passed), summary, worst, where, detail)


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in d.items())


def in_frame(o: Any, pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions (K + 1, n, 3) in the frame of obstacle ``o`` (a moving obstacle translates by
    velocity * t; both motions are linear within a step, so segments stay segments)."""
    if not getattr(o, "moving", False):
        return pos
    return pos - np.asarray(o.velocity) * np.asarray(times, dtype=float)[:, None, None]


def fcl_distances(obstacles: Sequence[Any], pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """FCL signed distance of positions (K + 1, n, 3) at ``times`` (K + 1,) to every obstacle
    where it is at that time: (n_obs, K + 1, n)."""
    if not obstacles:
        return np.empty((0, *pos.shape[:-1]))
    return np.stack([fcl_signed_distance(o, in_frame(o, pos, times)) for o in obstacles])


def contract_tolerance_detail(scenario: Any) -> dict[str, float]:
    """The tolerance rule of :func:`contract_tolerance` for the JSON detail."""
    return {"base": CLEARANCE_TOL, "per_step": float(scenario.mpc.feasibility_tolerance)}


def contract_tolerance(scenario: Any, n_samples: int) -> np.ndarray:
    """Tolerance (m) at samples k = 0..n-1: CLEARANCE_TOL + k * feasibility_tolerance."""
    return CLEARANCE_TOL + np.arange(n_samples) * float(scenario.mpc.feasibility_tolerance)


def check_clearance_sampled(scenario: Any, fl: Flight, sd: np.ndarray) -> Check:
    """Minimum FCL clearance at the samples and collisions (distance < -CLEARANCE_TOL)."""
    obs = scenario.obstacles
    if not len(obs):
        return Check("clearance_sampled", True, "no obstacles", None, {}, {"collisions": 0})
    j, k, i = np.unravel_index(int(np.argmin(sd)), sd.shape)
    worst = float(sd[j, k, i])
    where = where_of(fl.times, fl.names, k, i, obstacle=obs[j].name, states=fl.label)
    collisions = int(np.sum(sd < -CLEARANCE_TOL))
    summary = f"min {worst + 0.0:.3f} m{at_text(where)}; {collisions} collisions"
    detail = {
        "unit": "m",
        "tolerance": CLEARANCE_TOL,
        "collisions": collisions,
        "by_obstacle_m": {o.name: float(sd[q].min()) for q, o in enumerate(obs)},
    }
    return Check("clearance_sampled", collisions == 0, summary, worst, where, detail)


def check_protection_zone(scenario: Any, fl: Flight, sd: np.ndarray) -> Check:
    """Protection-zone intrusions; an intrusion may not grow beyond the initial one."""
    rp = float(scenario.mpc.protection_radius)
    obs = scenario.obstacles
    K1 = fl.pos.shape[0]
    tol = contract_tolerance(scenario, K1)[None, 1:, None]
    depth = intrusion_growth(sd, rp)  # metrics.py's rule: (n_obs, K, n), m
    inside = sd[:, 1:] < rp
    detail = {
        "unit": "m",
        "protection_radius_m": rp,
        "intrusions": int(np.sum(sd < rp - METRICS_TOL)),
        "growth_samples_metrics_rule": int(np.sum(depth > METRICS_TOL)),
        "growth_samples_beyond_tolerance": int(np.sum(depth > tol)),
        "tolerance_m": contract_tolerance_detail(scenario),
        "initial_intrusions": {
            f"{o.name} / {fl.names[i]}": float(rp - sd[q, 0, i])
            for q, o in enumerate(obs)
            for i in range(sd.shape[2])
            if sd[q, 0, i] < rp - METRICS_TOL
        },
    }
    if not np.any(inside):
        return Check("protection_zone", True, "no intrusion after the start", None, {}, detail)
    masked = np.where(inside, depth, -np.inf)
    j, k, i = np.unravel_index(int(np.argmax(masked)), masked.shape)
    worst = float(masked[j, k, i])
    where = where_of(fl.times, fl.names, k + 1, i, obstacle=obs[j].name, states=fl.label)
    n_beyond = detail["growth_samples_beyond_tolerance"]
    growth = f"max growth {worst:.3g} m{at_text(where)}" if worst > 0 else "no growth"
    summary = (
        f"{detail['intrusions']} samples within R^p = {rp:g} m, "
        f"{n_beyond} deeper than at the start; {growth}"
    )
    return Check("protection_zone", n_beyond == 0, summary, worst, where, detail)


def uav_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def check_separation_sampled(scenario: Any, fl: Flight) -> Check:
    """Distance between every pair of UAVs at every sample (>= 2 R^p)."""
    rp = float(scenario.mpc.protection_radius)
    a, b = uav_pairs(fl.pos.shape[1])
    if not len(a):
        return Check("separation_sampled", True, "one UAV", None, {}, {"violations": 0})
    d = np.linalg.norm(fl.pos[:, a] - fl.pos[:, b], axis=-1)  # (K + 1, pairs)
    k, p = np.unravel_index(int(np.argmin(d)), d.shape)
    worst = float(d[k, p])
    where = where_of(fl.times, fl.names, k, a[p], other=fl.names[b[p]], states=fl.label)
    tol = contract_tolerance(scenario, d.shape[0])[:, None]
    n_bad = int(np.sum(d < 2 * rp - tol))
    summary = f"min {worst:.3f} m (2 R^p = {2 * rp:g} m){at_text(where)}; {n_bad} violations"
    detail = {
        "unit": "m",
        "required_m": 2 * rp,
        "violations": n_bad,
        "violations_metrics_rule": int(np.sum(d < 2 * rp - METRICS_TOL)),
        "tolerance_m": contract_tolerance_detail(scenario),
    }
    return Check("separation_sampled", n_bad == 0, summary, worst, where, detail)


def where_of(times: np.ndarray, names: Sequence[str], k: int, i: int, **extra: Any) -> dict:
    return {"t": float(times[k]), "uav": names[i], **extra}


def at_text(where: dict[str, Any]) -> str:
    """`` at t = 3.5 s UAV2 (jungle area 1)`` for the one-line summaries."""
    if not where:
        return ""
    who = where["uav"] + (f"-{where['other']}" if "other" in where else "")
    extra = [str(where[k]) for k in ("obstacle", "bound", "state", "constraint") if k in where]
    if where.get("states") == "resimulated":
        extra.append("re-simulated flight")
    return f" at t = {where['t']:.4g} s {who}" + (f" ({', '.join(extra)})" if extra else "")


#: the sides of :meth:`Workspace.row` as ``[workspace]`` keys, and what they are
_SIDE_NAMES = {
    "x_min_m": "x_min",
    "x_max_m": "x_max",
    "y_min_m": "y_min",
    "y_max_m": "y_max",
    "z_min_m": "the ground",
    "z_max_m": "the ceiling",
}


def check_workspace(scenario: Any, fl: Flight) -> Check:
    """Margins of every sample to the workspace bounds (module docstring, ``workspace``).

    The margin to a side is affine along a step's segment, so its minimum over the segment is
    at an end point: checking the samples checks the whole flight. Fails on a position outside
    a bound (margin < -CLEARANCE_TOL) and on a margin below R^p that is deeper than at the
    start beyond the contract tolerance (the rule of ``protection_zone``).
    """
    ws = getattr(scenario, "workspace", UNBOUNDED)
    rp = float(scenario.mpc.protection_radius)
    empty = {"bounded": False, "samples_outside": 0, "zone_intrusions": 0, "min_margin_m": None}
    if not ws.bounded:
        return Check("workspace", True, "unbounded: nothing to check", None, {}, empty)
    margins = np.moveaxis(ws.margins(fl.pos), -1, 0)  # (6 sides, K + 1, n), m; inf: unbounded
    finite = [q for q in range(len(KEYS)) if math.isfinite(ws.row()[q])]
    margins = margins[finite]
    keys = [KEYS[q] for q in finite]
    clearance = margins.min(axis=0)  # (K + 1, n)
    q, k, i = np.unravel_index(int(np.argmin(margins)), margins.shape)
    worst = float(margins[q, k, i])
    where = where_of(fl.times, fl.names, k, i, bound=keys[q], states=fl.label)
    tol = contract_tolerance(scenario, fl.pos.shape[0])[None, 1:, None]
    depth = intrusion_growth(margins, rp)  # (sides, K, n), m
    outside = int(np.sum(clearance < -CLEARANCE_TOL))
    n_beyond = int(np.sum(depth > tol))
    detail = {
        "unit": "m",
        "bounded": True,
        "bounds_m": {key: float(ws.row()[KEYS.index(key)]) for key in keys},
        "protection_radius_m": rp,
        "min_margin_m": worst,
        "samples_outside": outside,
        "zone_intrusions": int(np.sum(clearance < rp - METRICS_TOL)),
        "growth_samples_metrics_rule": int(np.sum(depth > METRICS_TOL)),
        "growth_samples_beyond_tolerance": n_beyond,
        "tolerance_m": contract_tolerance_detail(scenario),
        "by_bound_m": {key: float(margins[j].min()) for j, key in enumerate(keys)},
        "along_steps": "margins are affine along a segment: the samples hold every minimum",
    }
    bound = float(ws.row()[KEYS.index(keys[q])])
    summary = (
        f"min margin {worst + 0.0:.3f} m to {_SIDE_NAMES[keys[q]]} "
        f"(workspace.{keys[q]} = {bound:g} m){at_text(where)}; {outside} samples outside, "
        f"{detail['zone_intrusions']} within R^p = {rp:g} m, {n_beyond} deeper than at the start"
    )
    return Check("workspace", outside == 0 and n_beyond == 0, summary, worst, where, detail)

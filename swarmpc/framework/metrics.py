"""Metrics of a closed-loop run, computed from the recorded states with the one geometry."""

from __future__ import annotations

from typing import Any

import numpy as np


def table5_violations(states: np.ndarray, model: Any, dt: float, tol: float = 1e-6) -> dict:
    """Count samples outside the Table 5 bounds and rate limits (eq. 5) on realised states.

    ``states`` (K + 1, n_uav, 6). Yaw bounds only when the model enforces them.
    """
    v, psi, lam = states[..., 2], states[..., 3], states[..., 5]
    rv = np.diff(v, axis=0) / dt
    rpsi = np.diff(psi, axis=0) / dt
    rl = np.diff(lam, axis=0) / dt
    out = {
        "v_bounds": int(np.sum((v < model.v_min - tol) | (v > model.v_max + tol))),
        "lambda_bounds": int(
            np.sum((lam < model.lambda_min - tol) | (lam > model.lambda_max + tol))
        ),
        "dv_rate": int(np.sum(np.abs(rv) > model.dv_max + tol)),
        "dpsi_rate": int(np.sum(np.abs(rpsi) > model.dpsi_max + tol)),
        "dlambda_rate": int(np.sum(np.abs(rl) > model.dlambda_max + tol)),
    }
    if model.enforce_yaw_bounds:
        out["psi_bounds"] = int(np.sum((psi < model.psi_min - tol) | (psi > model.psi_max + tol)))
    out["total"] = int(sum(out.values()))
    return out


def intrusion_growth(sd: np.ndarray, rp: float) -> np.ndarray:
    """How far (m) each sample after the start is deeper in a protection zone than allowed.

    The paper's start lies inside jungle area 1's protection zone (READING.md), so the
    allowed clearance is ``min(R^p, sd(0))``: positive values mean the intrusion grew.
    ``sd`` (..., K + 1, n_uav) signed distances over the samples; returns (..., K, n_uav).
    """
    return np.minimum(rp, sd[..., :1, :]) - sd[..., 1:, :]


def formation_errors(run: Any) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical slot errors (m), each (K + 1, n_uav)."""
    K = run.steps_done
    st = run.states[: K + 1]
    ref = run.reference[: K + 1]
    e_xy = np.hypot(st[..., 0] - ref[..., 0], st[..., 1] - ref[..., 1])
    e_z = st[..., 4] - ref[..., 2]
    return e_xy, e_z


def formed_times(run: Any, threshold: float = 1.0) -> list[dict]:
    """Per formation phase, the first time every UAV is within ``threshold`` m of its slot in
    the horizontal plane (the paper's top view, Fig. 9)."""
    e_xy, _ = formation_errors(run)
    t = run.times[: run.steps_done + 1]
    out = []
    for ph in run.scenario.formation.phases:
        mask = (t >= ph.t_start - 1e-9) & (t < ph.t_end + 1e-9)
        ok = np.where(mask & np.all(e_xy <= threshold, axis=1))[0]
        out.append(
            {
                "shape": ph.shape,
                "t_start": ph.t_start,
                "formed_at": float(t[ok[0]]) if len(ok) else None,
            }
        )
    return out


def formation_gaps(run: Any, threshold: float = 1.0, min_samples: int = 2) -> list[dict]:
    """Intervals in which a formed formation was lost and when it was regained.

    Within each formation phase, after the first time every UAV is within ``threshold`` m of
    its slot horizontally (:func:`formed_times`), a gap starts at the first sample where some
    UAV is farther and ends at the next sample where all are within again (``regained_at`` is
    None if never). Gaps shorter than ``min_samples`` samples are ignored (noise at the
    threshold). ``obstacles``: names of the obstacles whose avoidance terms were on during the
    gap (the cause, e.g. the thunderstorm areas the formation splits around).
    """
    e_xy, _ = formation_errors(run)
    K = run.steps_done
    t = run.times[: K + 1]
    ok = np.all(e_xy <= threshold, axis=1)
    out = []
    for ph in run.scenario.formation.phases:
        idx = np.where((t >= ph.t_start - 1e-9) & (t < ph.t_end + 1e-9))[0]
        formed = idx[ok[idx]]
        if not len(formed):
            continue
        i = int(formed[0])
        last = int(idx[-1])
        while i <= last:
            if ok[i]:
                i += 1
                continue
            j = i
            while j <= last and not ok[j]:
                j += 1
            if j - i >= min_samples:
                names: set[str] = set()
                for kk in range(i, min(j, K)):
                    for act in run.active[kk]:
                        names.update(name for name, _mode in act)
                out.append(
                    {
                        "shape": ph.shape,
                        "lost_at": float(t[i]),
                        "regained_at": float(t[j]) if j <= last else None,
                        "max_error_m": float(e_xy[i:j].max()),
                        "obstacles": sorted(names),
                    }
                )
            i = j
    return out


def run_metrics(run: Any) -> dict:
    """The summary metrics of a run (all from the recorded states and the one geometry)."""
    sc = run.scenario
    K = run.steps_done
    st = run.states[: K + 1]
    pos = st[..., [0, 1, 4]]
    rp = sc.mpc.protection_radius
    n = sc.n_uav
    # separation
    if n > 1:
        d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
        iu = np.triu_indices(n, 1)
        pair = d[:, iu[0], iu[1]]
        min_sep = float(pair.min())
        sep_viol = int(np.sum(pair < 2 * rp - 1e-6))
    else:
        min_sep, sep_viol = float("inf"), 0
    clear = {}
    intrusions = 0
    intrusions_after_start = 0
    collisions = 0
    for o in sc.obstacles:
        sd = o.signed_distance_at(pos, run.times[: K + 1, None])  # moving obstacles: at t_k
        clear[o.name] = float(sd.min())
        intrusions += int(np.sum(sd < rp - 1e-6))
        intrusions_after_start += int(np.sum(intrusion_growth(sd, rp) > 1e-6))
        collisions += int(np.sum(sd < 0))
    e_xy, e_z = formation_errors(run)
    st_t = run.solve_time[:K]
    statuses: dict[str, int] = {}
    for row in run.status[:K]:
        for s in row:
            statuses[s] = statuses.get(s, 0) + 1
    fallbacks: dict[str, int] = {}
    for row in run.fallback[:K]:
        for f in row:
            if f is not None:
                fallbacks[f] = fallbacks.get(f, 0) + 1
    switches = int(np.sum(np.diff(run.horizon[:K], axis=0) != 0)) if K > 1 else 0
    return {
        "min_separation_m": min_sep,
        "separation_violations": sep_viol,
        "min_clearance_m": min(clear.values()) if clear else None,
        "clearance_by_obstacle_m": clear,
        "protection_zone_intrusions": intrusions,
        "intrusion_growth_after_start": intrusions_after_start,
        "collisions": collisions,
        "table5_violations": table5_violations(st, sc.model, sc.dt),
        "plan_violation_max": float(np.nanmax(run.violation[:K])) if K else None,
        "formation_error_xy_final_m": float(e_xy[-1].max()),
        "formation_error_xy_max_m": float(e_xy.max()),
        "formation_error_xy_mean_m": float(e_xy.mean()),
        "formation_error_z_final_m": float(np.abs(e_z[-1]).max()),
        "formation_error_z_max_m": float(np.abs(e_z).max()),
        "formed": formed_times(run),
        "formation_gaps": formation_gaps(run),
        "horizon_switches": switches,
        "horizon_values": sorted({int(h) for h in np.unique(run.horizon[:K])}) if K else [],
        "solve_time_median_s": float(np.nanmedian(st_t)) if K else None,
        "solve_time_p95_s": float(np.nanpercentile(st_t, 95)) if K else None,
        "solve_time_max_s": float(np.nanmax(st_t)) if K else None,
        "status_counts": statuses,
        "fallback_counts": fallbacks,
        "communication": getattr(run, "comm", None),
    }

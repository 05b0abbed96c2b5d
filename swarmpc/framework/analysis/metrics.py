"""Metrics of a closed-loop run, computed from the recorded states with the one geometry.

The safety figures (collisions along the steps and at the samples, clearances, separations,
protection-zone and workspace counts, Table 5) and the certificate are those of
``swarmpc verify``: :func:`run_metrics` runs :func:`swarmpc.framework.analysis.verify.flight_checks`
on the in-memory flight, so ``summary.json`` and the certificate of its directory cannot differ.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class SafetyFigures:
    """The safety figures of one flight, read from its checks
    (:func:`swarmpc.framework.analysis.verify.summary_figures`; lengths in m).

    Attributes
    ----------
    collisions
        Steps (k, UAV, obstacle) whose segment p(k) -> p(k+1) goes into an obstacle (a
        sample inside counts for the steps on either side of it).
    collisions_at_samples
        Samples inside an obstacle.
    deepest_penetration_m
        Deepest point inside an obstacle along the steps (0 without a collision).
    min_clearance_m, clearance_by_obstacle_m
        Smallest clearance along the steps, overall and per obstacle name (None and {}
        without obstacles).
    min_clearance_at_samples_m
        Smallest clearance at the samples.
    protection_zone_intrusions, intrusion_growth_after_start
        Samples closer than R^p to an obstacle, and those deeper than at the start.
    min_separation_m, separation_violations
        Smallest UAV-UAV distance at the samples and samples closer than 2 R^p (None and 0
        for one UAV; :func:`run_metrics` writes inf for None).
    min_separation_along_steps_m, separation_violations_along_steps
        Smallest distance along the steps and steps closer than 2 R^p.
    workspace_min_margin_m, workspace_violations, workspace_zone_intrusions
        Smallest margin to a workspace bound (None when unbounded), samples outside the
        bounds, samples within R^p of a bound.
    table5_violations
        The counts of :func:`table5_violations` by limit, with ``"total"``.
    """

    collisions: int
    collisions_at_samples: int
    deepest_penetration_m: float
    min_clearance_m: float | None
    clearance_by_obstacle_m: dict[str, float]
    min_clearance_at_samples_m: float | None
    protection_zone_intrusions: int
    intrusion_growth_after_start: int
    min_separation_m: float | None
    separation_violations: int
    min_separation_along_steps_m: float | None
    separation_violations_along_steps: int
    workspace_min_margin_m: float | None
    workspace_violations: int
    workspace_zone_intrusions: int
    table5_violations: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        """The figures by name, as ``summary.json`` holds them."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclasses.dataclass(frozen=True)
class RunMetrics:
    """The summary metrics of a closed-loop run (:func:`run_metrics`).

    Attributes
    ----------
    safety
        The safety figures (:class:`SafetyFigures`), those ``swarmpc verify`` recomputes.
    safety_layer
        :func:`safety_layer_counts` of the run's safety-layer verdicts.
    certificate
        :func:`swarmpc.framework.analysis.verify.certificate_summary` of the flight checks.
    plan_violation_max
        Largest summed hard-row violation of an applied plan (None without steps).
    formation_error_xy_final_m, formation_error_xy_max_m, formation_error_xy_mean_m
        Horizontal slot error (m) of the worst UAV at the end, the largest, and the mean over
        samples and UAVs.
    formation_error_z_final_m, formation_error_z_max_m
        Vertical slot error (m) of the worst UAV at the end, and the largest.
    formed, formation_gaps
        :func:`formed_times` and :func:`formation_gaps`.
    end_s, last_detection_s
        Time (s) of the last sample, and of the last obstacle detection (None: none).
    horizon_switches, horizon_values
        Changes of N_p over the steps (eq. 23), and the values used.
    solve_time_median_s, solve_time_p95_s, solve_time_max_s
        Per UAV-step solve time (s; None without steps).
    status_counts, fallback_counts
        UAV-steps by solver status and by fallback of the chain.
    communication
        The channel statistics of a faulty link (None: perfect links).
    leader_hold
        What the blocked-path rule did (:class:`swarmpc.framework.control.holding.LeaderHold`
        as a dict; None: the leader's path is not blocked, or the rule is off).
    """

    safety: SafetyFigures
    safety_layer: dict[str, Any]
    certificate: dict[str, Any]
    plan_violation_max: float | None
    formation_error_xy_final_m: float
    formation_error_xy_max_m: float
    formation_error_xy_mean_m: float
    formation_error_z_final_m: float
    formation_error_z_max_m: float
    formed: list[dict[str, Any]]
    formation_gaps: list[dict[str, Any]]
    end_s: float
    last_detection_s: float | None
    horizon_switches: int
    horizon_values: list[int]
    solve_time_median_s: float | None
    solve_time_p95_s: float | None
    solve_time_max_s: float | None
    status_counts: dict[str, int]
    fallback_counts: dict[str, int]
    communication: Any = None
    leader_hold: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        """The metrics as ``summary.json`` holds them: flat, the safety figures after
        ``safety_layer`` and before ``certificate``."""
        out: dict[str, Any] = {"safety_layer": self.safety_layer, **self.safety.to_dict()}
        for f in dataclasses.fields(self):
            if f.name not in ("safety", "safety_layer"):
                out[f.name] = getattr(self, f.name)
        return out


def table5_violations(
    states: np.ndarray,
    model: Any,
    dt: float,
    tol: float = 1e-6,
    controls: np.ndarray | None = None,
) -> dict:
    """Count violated limits of the realised states: the model's
    :meth:`~swarmpc.framework.core.protocols.MotionModel.state_limit_violations` (for the paper's
    model the Table 5 bounds and the rate limits of eq. 5).

    ``states`` (K + 1, n_uav, n_x), ``controls`` (K, n_uav, n_u) the applied controls (None:
    none recorded); returns counts by name and ``"total"``.
    """
    if controls is None:
        controls = np.zeros((0, *states.shape[1:-1], model.n_u))
    return model.state_limit_violations(states, controls, dt, tol)


def intrusion_growth(sd: np.ndarray, rp: float) -> np.ndarray:
    """How far (m) each sample after the start is deeper in a protection zone than allowed.

    The paper's start lies inside jungle area 1's protection zone (Table 2: UAV1 and UAV6 start
    at z = 6 m, on the top face of the 6 m high jungle of Table 6), so the allowed clearance is
    ``min(R^p, sd(0))``: positive values mean the intrusion grew.
    ``sd`` (..., K + 1, n_uav) signed distances over the samples; returns (..., K, n_uav).
    """
    return np.minimum(rp, sd[..., :1, :]) - sd[..., 1:, :]


def formation_errors(run: Any) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical slot errors (m), each (K + 1, n_uav)."""
    K = run.steps_done
    st = run.states[: K + 1]
    ref = run.reference[: K + 1]
    pos, _ = run.scenario.model.kinematics(st)
    e_xy = np.hypot(pos[..., 0] - ref[..., 0], pos[..., 1] - ref[..., 1])
    e_z = pos[..., 2] - ref[..., 2]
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


def last_detection_time(run: Any) -> float | None:
    """The last sample time (s) at which some UAV detected an obstacle (None if none ever
    did): when the obstacle field was behind the swarm."""
    K = run.steps_done
    seen = [k for k in range(K) if any(len(act) for act in run.active[k])]
    return float(run.times[seen[-1]]) if seen else None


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


def run_metrics(run: Any) -> RunMetrics:
    """The summary metrics of a run (all from the recorded states and the one geometry).

    Parameters
    ----------
    run
        A :class:`~swarmpc.framework.control.simulator.RunResult` (its first ``steps_done`` steps).

    Returns
    -------
    RunMetrics
        ``safety`` holds the figures of :func:`swarmpc.framework.analysis.verify.summary_figures`
        (``min_separation_m`` inf for a single UAV); :meth:`RunMetrics.to_dict` is what
        ``summary.json`` holds.
    """
    from swarmpc.framework.analysis.verify import (  # deferred: cycle metrics -> verify -> metrics
        certificate_summary,
        flight_checks,
        summary_figures,
    )

    K = run.steps_done
    st = run.states[: K + 1]
    checks, recorded = flight_checks(run.scenario, run.times[: K + 1], st, run.controls[:K])
    safety = summary_figures(recorded)
    if safety.min_separation_m is None:
        safety = dataclasses.replace(safety, min_separation_m=math.inf)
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
    return RunMetrics(
        safety=safety,
        safety_layer=safety_layer_counts(run.safety[:K]),
        certificate=certificate_summary(checks),
        plan_violation_max=float(np.nanmax(run.violation[:K])) if K else None,
        formation_error_xy_final_m=float(e_xy[-1].max()),
        formation_error_xy_max_m=float(e_xy.max()),
        formation_error_xy_mean_m=float(e_xy.mean()),
        formation_error_z_final_m=float(np.abs(e_z[-1]).max()),
        formation_error_z_max_m=float(np.abs(e_z).max()),
        formed=formed_times(run),
        formation_gaps=formation_gaps(run),
        end_s=float(run.times[K]),
        last_detection_s=last_detection_time(run),
        horizon_switches=switches,
        horizon_values=sorted({int(h) for h in np.unique(run.horizon[:K])}) if K else [],
        solve_time_median_s=float(np.nanmedian(st_t)) if K else None,
        solve_time_p95_s=float(np.nanpercentile(st_t, 95)) if K else None,
        solve_time_max_s=float(np.nanmax(st_t)) if K else None,
        status_counts=statuses,
        fallback_counts=fallbacks,
        communication=getattr(run, "comm", None),
        leader_hold=hold.to_dict() if (hold := getattr(run, "leader_hold", None)) else None,
    )


def safety_layer_counts(verdicts: Sequence[Sequence[str | None]]) -> dict[str, Any]:
    """Counts of the safety layer's verdicts (docs/safety.md) over steps x UAVs.

    Parameters
    ----------
    verdicts
        Per step, per UAV: None (the plan held every hard row), ``"manoeuvre:<name>"`` or
        ``"uncertified"`` (:attr:`swarmpc.framework.control.uav_controller.UAVRecord.safety`).

    Returns
    -------
    dict
        ``{"uav_steps", "certified_as_planned", "manoeuvres", "uncertified",
        "by_manoeuvre": {name: count}, "first_uncertified": {"k", "uav"} or None}``.
    """
    by: dict[str, int] = {}
    n = planned = unc = 0
    first = None
    for k, row in enumerate(verdicts):
        for i, v in enumerate(row):
            n += 1
            if v is None:
                planned += 1
            elif v == "uncertified":
                unc += 1
                if first is None:
                    first = {"k": k, "uav": i}
            else:
                name = v.split(":", 1)[-1]
                by[name] = by.get(name, 0) + 1
    return {
        "uav_steps": n,
        "certified_as_planned": planned,
        "manoeuvres": int(sum(by.values())),
        "uncertified": unc,
        "by_manoeuvre": dict(sorted(by.items())),
        "first_uncertified": first,
    }

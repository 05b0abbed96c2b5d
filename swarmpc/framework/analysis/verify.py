"""Certified clearance of a result directory: ``swarmpc verify DIR``.

:func:`verify_result` reads ``scenario.toml`` and ``trajectory.csv`` of a directory written by
``swarmpc run`` and checks the recorded flight independently of the controller that produced
it. The outcome is a :class:`Certificate`: one :class:`Check` per property, each with a verdict,
its worst figure and where it happens (time, UAV, obstacle or other UAV).

The same checks run on the in-memory flight when ``swarmpc run`` writes ``summary.json``
(:func:`flight_checks`, :func:`summary_figures`, :func:`certificate_summary`, called by
:func:`swarmpc.framework.analysis.metrics.run_metrics`): its counts, minima and its ``certificate``
are the ones ``swarmpc verify`` recomputes, and ``swarmpc verify`` fails a directory whose
``summary.json`` says otherwise (check ``summary_agreement``).

Checks
------
``resimulation``
    From the scenario's X(0) (``[[uavs]]``, so the first recorded row is checked too) the
    recorded controls are applied through the scenario's model (``model.step_batch``, eq. 3)
    and every recorded state is compared with the re-simulated one. Passes when the largest
    absolute difference of any state component is at most :data:`RESIM_TOL` (the CSV stores
    ``repr`` floats, which round-trip exactly: an untouched directory differs by 0 or a few
    ulp; a changed control or a moved UAV differs by metres).
``table5``
    Bounds and rate limits of Table 5 / eq. 5, counted with
    :func:`swarmpc.framework.analysis.metrics.table5_violations` (the rule of ``summary.json``) and
    the worst row of the model's own constraint rows (``model.step_rows``, ``g <= 0``), both with
    :data:`TABLE5_TOL`.
``clearance_sampled``
    FCL signed distance (:func:`swarmpc.obstacles.fcl_geometry.fcl_signed_distance`, a sphere
    of radius 0 at the UAV) of every UAV at every sample to every obstacle. A collision is a
    distance below ``-CLEARANCE_TOL`` (FCL agrees with the exact distance to 1e-7 m; the paper
    scenario starts UAV1 and UAV6 exactly on the top face of jungle area 1).
``protection_zone``
    Samples closer than R^p to an obstacle. The paper scenario starts inside jungle area 1's
    protection zone (Table 2: UAV1 and UAV6 start at z = 6 m, on the top face of the 6 m high
    jungle of Table 6), so an intrusion is allowed when it does not grow beyond the initial
    one: the rule of ``metrics.intrusion_growth`` (``intrusion_growth_after_start``),
    ``sd(k) >= min(R^p, sd(0))``. The tolerance is the controller's own contract: every plan
    meets its hard clearance rows (metres) to ``mpc.feasibility_tolerance`` and the required
    clearance of step k is min(R^p, sd(k)), so after k steps a clearance may have crept
    ``k * feasibility_tolerance`` below the initial one; a sample fails when it is deeper than
    ``CLEARANCE_TOL + k * feasibility_tolerance`` (1.4e-6 m after 14 steps in the 20 s paper
    run, where ``summary.json``'s fixed 1e-6 counts one sample; both counts are reported).
``separation_sampled``
    Distance between every pair of UAVs at every sample, at least 2 R^p (same tolerance rule).
``clearance_continuous``
    Along each step's motion (below). Two methods; either one finding a penetration deeper
    than ``CLEARANCE_TOL`` fails the check, and so does a certified lower bound below
    ``-CLEARANCE_TOL`` (the flight could not be proved clear).
``separation_continuous``
    Closed-form minimum distance between two UAVs moving linearly over the step; it must stay
    at least 2 R^p (the two protection spheres never overlap), with the tolerance rule of
    ``separation_sampled`` at the step's end. This is the definition of the planner's
    separation rows (:func:`swarmpc.framework.core.kernel.segment_separation` >= 2 R^p along
    every step), so a flight the planner kept apart is certified by the same number.
    ``fcl.continuousCollide`` of a sphere of radius 2 R^p around one UAV and a point at the
    other, both translating, is run as a cross-check on the steps whose closed-form minimum
    is below 2 R^p and reported (``fcl_agrees``: FCL finds a contact on every step that is
    below 2 R^p beyond the tolerance).
``workspace``
    The bounds of ``[workspace]`` (:class:`swarmpc.framework.mission.workspace.Workspace`): the
    ground ``z_min``, the ceiling ``z_max`` and the horizontal box, each side a plane. The margin of
    a position to a side is affine in the position, so along a step's straight segment (below)
    it is affine in the time and its minimum is at one of the two end points: the samples
    decide the check for the whole flight, no sub-sampling is needed. A position outside a
    bound (margin below ``-CLEARANCE_TOL``, e.g. a UAV in the ground) fails, and so does a
    margin below R^p, with the rule and the tolerance of ``protection_zone``: the R^p zone of
    the ground is the protection zone of an obstacle. Passes with nothing to check when every
    side is unbounded (the paper).
``summary_agreement``
    ``summary.json``'s counts, minima and certificate (:func:`summary_figures`,
    :func:`certificate_summary`) against the ones recomputed here on the recorded flight. A
    field that differs (numbers beyond :data:`AGREEMENT_TOL`) or is missing fails the check,
    so a ``summary.json`` that hides a collision is not certified. Passes when the directory
    has no ``summary.json``.

The motion between samples
--------------------------
Eq. 3 advances the position with the velocity of sample k held over the whole step:
``x(k+1) = x(k) + v(k) tau sin(psi(k))``, ``y(k+1) = y(k) + v(k) tau cos(psi(k))``,
``z(k+1) = z(k) + lambda(k) tau``. The position path the model implies on [t_k, t_k+1] is
therefore exactly the straight segment p(k) -> p(k+1) at constant speed; linear interpolation
of the positions has no interpolation error with respect to eq. 3. (Read as samples of a
continuous-time flight with the accelerations allowed by Table 5 instead, the path stays within
``tau^2 / 8 * sqrt((v_max dpsi_max)^2 + dv_max^2 + dlambda_max^2)`` = 0.19 m of the chord for
the paper's values; the certificate does not add this margin.)

Continuous clearance, method 1 (FCL)
    ``fcl.continuousCollide`` (conservative advancement, translation only) of a point
    (``fcl.Sphere(0)``) moving p(k) -> p(k+1) against the obstacle's collision object; for a
    solid cut by its base plane (``Obstacle.fcl_base``: a hemisphere) the segment is first
    clipped to z >= z_base (below the base plane the half-ball
    is empty, above it the half-ball and its full sphere coincide). A contact at time of contact
    s_c is a touch or a penetration: it is confirmed by the FCL signed distance searched on
    [s_c, 1] with the search of method 2. Only confirmed contacts fail the check (a UAV that
    starts on a surface and flies along or away from it touches without penetrating). Broad
    phase: only segments whose end-point Lipschitz bound (below) is at most ``CLEARANCE_TOL``
    are queried; any other segment provably stays clear.
Continuous clearance, method 2 (sub-sampling with a certified bound)
    The FCL signed distance at :data:`SUBSTEPS` + 1 equally spaced points of the segment; the
    minimum is the reported continuous clearance (an upper bound on the true minimum). A
    signed distance is 1-Lipschitz, so on an interval of length h with end values a, b the
    true minimum is at least ``(a + b - h) / 2``; for the convex built-in obstacles (sphere,
    cylinder, hemisphere) the signed distance along a line is also convex, so the secant of a
    neighbouring interval extended over it is a lower bound as well (this certifies a UAV
    sliding along a face, where the Lipschitz bound alone gives -h/2). The interval of lowest
    bound is then bisected, up to :data:`REFINE_BUDGET` extra evaluations per segment, until a
    penetration is found or the bound is within :data:`MIN_GAP` (1 mm) of the smallest value
    found and above ``-CLEARANCE_TOL``: the minimum is then located to 1 mm and certified.
    Segments whose end-point Lipschitz bound already exceeds both the obstacle's smallest
    sampled clearance and ``-CLEARANCE_TOL`` can hold neither the minimum nor a penetration and
    are not sub-sampled. The certificate reports the worst sub-sampled clearance (t, UAV,
    obstacle) and the certified lower bound. (Without the refinement the error of the minimum
    of the sub-samples would be up to half a sub-step, |p(k+1) - p(k)| / (2 SUBSTEPS) <= 0.375
    m at v_max tau = 7.5 m; in the paper run the 10 sub-samples alone overestimate the
    clearance to mountain area 2 along UAV4's step at t = 57.5 s by 4.6 cm.)

When the re-simulation fails, the recorded and the re-simulated flights differ and every state
check is run on both; a check fails if it fails on either (``where.states`` names which).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.certificate import (
    AGREEMENT_TOL,
    CHECK_TITLES,
    CLEARANCE_TOL,
    FLIGHT_CHECKS,
    METRICS_TOL,
    RESIM_TOL,
    TABLE5_TOL,
    Certificate,
    Check,
    agrees,
    write_certificate,
)
from swarmpc.framework.analysis.continuous_checks import (
    MIN_GAP,
    REFINE_BUDGET,
    SUBSTEPS,
    check_clearance_continuous,
    check_separation_continuous,
    closest_approach,
)
from swarmpc.framework.analysis.metrics import SafetyFigures
from swarmpc.framework.analysis.recorded_flight import RecordedFlight, read_trajectory
from swarmpc.framework.analysis.results import (
    json_ready,
    read_scenario,
    read_summary,
    result_directory,
)
from swarmpc.framework.analysis.sampled_checks import (
    Flight,
    at_text,
    check_clearance_sampled,
    check_protection_zone,
    check_separation_sampled,
    check_table5,
    check_workspace,
    fcl_distances,
    where_of,
)
from swarmpc.framework.core.errors import ConfigurationError

__all__ = [
    "AGREEMENT_TOL",
    "CHECK_TITLES",
    "CLEARANCE_TOL",
    "FLIGHT_CHECKS",
    "METRICS_TOL",
    "MIN_GAP",
    "REFINE_BUDGET",
    "RESIM_TOL",
    "SUBSTEPS",
    "TABLE5_TOL",
    "Certificate",
    "Check",
    "RecordedFlight",
    "certificate_summary",
    "check_clearance_continuous",
    "check_clearance_sampled",
    "check_protection_zone",
    "check_resimulation",
    "check_separation_continuous",
    "check_separation_sampled",
    "check_summary_agreement",
    "check_table5",
    "check_workspace",
    "closest_approach",
    "flight_checks",
    "read_trajectory",
    "resimulate",
    "summary_figures",
    "verify_result",
    "write_certificate",
]

_MISSING: Any = object()


# --------------------------------------------------------------------------- re-simulation


def resimulate(scenario: Any, controls: np.ndarray) -> np.ndarray:
    """Eq. 3 from the scenario's X(0) under ``controls`` (K, n_uav, n_u): (K + 1, n_uav, n_x)."""
    model, dt = scenario.model, scenario.dt
    X = np.empty((controls.shape[0] + 1, *np.shape(scenario.initial_states)))
    X[0] = scenario.initial_states
    for k in range(controls.shape[0]):
        X[k + 1] = model.step_batch(X[k], controls[k], dt)
    return X


def check_resimulation(
    scenario: Any, flight: RecordedFlight, resim: np.ndarray, names: Sequence[str]
) -> Check:
    """Compare the recorded states with the re-simulated ones (max abs difference)."""
    state_names = tuple(scenario.model.state_names)
    dev = np.abs(resim - flight.states)  # (K + 1, n, n_x)
    k, i, j = np.unravel_index(int(np.argmax(dev)), dev.shape)
    worst = float(dev[k, i, j])
    where = where_of(flight.times, names, k, i, state=state_names[j])
    bad = np.argwhere(dev > RESIM_TOL)
    first = None
    if len(bad):
        fk, fi, fj = bad[0]
        first = where_of(flight.times, names, fk, fi, state=state_names[fj])
    passed = bool(worst <= RESIM_TOL)
    summary = f"max deviation {worst:.3g} (tol {RESIM_TOL:g}){at_text(where) if worst > 0 else ''}"
    if first is not None:
        summary += f"; first mismatch{at_text(first)}"
    detail = {
        "tolerance": RESIM_TOL,
        "samples_off": int(np.sum(np.any(dev > RESIM_TOL, axis=-1))),
        "first_mismatch": first,
        "max_by_state": {s: float(dev[..., q].max()) for q, s in enumerate(state_names)},
        "initial_state": "scenario.toml [[uavs]]",
    }
    return Check("resimulation", passed, summary, worst, where, detail)


def state_checks(scenario: Any, fl: Flight) -> list[Check]:
    """Every check of one flight except the re-simulation, in report order."""
    sd = fcl_distances(scenario.obstacles, fl.pos, fl.times)  # (n_obs, K + 1, n)
    return [
        check_table5(scenario, fl),
        check_clearance_sampled(scenario, fl, sd),
        check_protection_zone(scenario, fl, sd),
        check_separation_sampled(scenario, fl),
        check_clearance_continuous(scenario, fl, sd),
        check_separation_continuous(scenario, fl),
        check_workspace(scenario, fl),
    ]


def _merge(recorded: Check, resimulated: Check) -> Check:
    """One check from both flights: the failing one if only one fails, else the recorded one."""
    main, other = recorded, resimulated
    if recorded.passed and not resimulated.passed:
        main, other = resimulated, recorded
    detail = {
        **main.detail,
        "other_flight": {"passed": other.passed, "worst": other.worst, "where": other.where},
    }
    return dataclasses.replace(main, passed=recorded.passed and resimulated.passed, detail=detail)


def _flight(label: str, scenario: Any, times: np.ndarray, X: np.ndarray, U: np.ndarray) -> Flight:
    pos = X[..., list(scenario.model.position_indices)]
    return Flight(label, times, X, U, pos, tuple(scenario.uav_names))


# --------------------------------------------------------------------------- flights


def flight_checks(
    scenario: Any, times: np.ndarray, states: np.ndarray, controls: np.ndarray
) -> tuple[list[Check], dict[str, Check]]:
    """Every check of :data:`FLIGHT_CHECKS` on one flight (recorded on disk or in memory).

    Parameters
    ----------
    scenario
        The scenario that was flown.
    times
        t_k (s), shape (K + 1,).
    states
        X(k) in the model's state order, shape (K + 1, n_uav, n_x).
    controls
        U(k) applied on [t_k, t_k+1), shape (K, n_uav, n_u).

    Returns
    -------
    checks
        The verdicts in report order; each state check is run on the re-simulated flight as
        well when the re-simulation fails (a check fails if it fails on either flight).
    recorded
        The state checks of the flight as given, by name (what :func:`summary_figures` reads).
    """
    flight = RecordedFlight(times=np.asarray(times, dtype=float), states=states, controls=controls)
    names = tuple(scenario.uav_names)
    resim = resimulate(scenario, controls)
    checks = [check_resimulation(scenario, flight, resim, names)]
    recorded = state_checks(scenario, _flight("recorded", scenario, flight.times, states, controls))
    if checks[0].passed:
        checks += recorded
    else:
        again = state_checks(
            scenario, _flight("resimulated", scenario, flight.times, resim, controls)
        )
        checks += [_merge(a, b) for a, b in zip(recorded, again, strict=True)]
    return checks, {c.name: c for c in recorded}


def summary_figures(checks: Mapping[str, Check]) -> SafetyFigures:
    """The safety figures of ``summary.json``, read from the checks of one flight.

    Parameters
    ----------
    checks
        The state checks of the flight by name (:func:`flight_checks`'s ``recorded``).

    Returns
    -------
    SafetyFigures
        ``collisions`` from ``clearance_continuous`` (steps deeper than
        :data:`CLEARANCE_TOL` into an obstacle), ``collisions_at_samples`` from
        ``clearance_sampled``, the protection-zone counts from ``protection_zone``
        (tolerance :data:`METRICS_TOL`), the separations from ``separation_sampled`` and
        ``separation_continuous``, the workspace figures from ``workspace`` and Table 5 from
        ``table5`` (:class:`~swarmpc.framework.analysis.metrics.SafetyFigures` says what each
        field holds).
    """
    cs, cc = checks["clearance_sampled"], checks["clearance_continuous"]
    sep, sep_c = checks["separation_sampled"], checks["separation_continuous"]
    pz, ws = checks["protection_zone"].detail, checks["workspace"].detail
    return SafetyFigures(
        collisions=int(cc.detail.get("penetrating_steps", 0)),
        collisions_at_samples=int(cs.detail.get("collisions", 0)),
        deepest_penetration_m=float(cc.detail.get("deepest_penetration_m", 0.0)),
        min_clearance_m=cc.worst if cc.worst is not None else cs.worst,
        clearance_by_obstacle_m=dict(
            cc.detail.get("by_obstacle_m") or cs.detail.get("by_obstacle_m", {})
        ),
        min_clearance_at_samples_m=cs.worst,
        protection_zone_intrusions=int(pz.get("intrusions", 0)),
        intrusion_growth_after_start=int(pz.get("growth_samples_metrics_rule", 0)),
        min_separation_m=sep.worst,
        separation_violations=int(sep.detail.get("violations_metrics_rule", 0)),
        min_separation_along_steps_m=sep_c.worst if sep_c.worst is not None else sep.worst,
        separation_violations_along_steps=int(sep_c.detail.get("steps_below", 0)),
        workspace_min_margin_m=ws.get("min_margin_m"),
        workspace_violations=int(ws.get("samples_outside", 0)),
        workspace_zone_intrusions=int(ws.get("zone_intrusions", 0)),
        table5_violations=dict(checks["table5"].detail["violations"]),
    )


def certificate_summary(checks: Sequence[Check]) -> dict[str, Any]:
    """The ``certificate`` object of ``summary.json``: the verdict of ``checks``.

    Returns
    -------
    dict
        ``{"certified": bool, "failed_checks": [name, ...], "checks": {name: {"passed": bool,
        "worst": float | None, "summary": str}}}``, in report order.
    """
    return {
        "certified": all(c.passed for c in checks),
        "failed_checks": [c.name for c in checks if not c.passed],
        "checks": {
            c.name: {"passed": c.passed, "worst": c.worst, "summary": c.summary} for c in checks
        },
    }


# --------------------------------------------------------------------------- summary.json


def _summary_agreement(
    directory: Path, recorded: Mapping[str, Check], checks: Sequence[Check]
) -> dict[str, dict[str, Any]]:
    """``summary.json``'s figures next to the recomputed ones: field -> ``{"summary": value
    in summary.json or "missing", "verified": recomputed value}`` (empty without the file).

    The figures of :func:`summary_figures` (``table5_violations`` by its total) come from
    the recorded flight; ``certificate.certified`` and ``certificate.failed_checks`` from
    ``checks`` (the flight checks, both flights when the re-simulation fails).
    """
    try:
        summary = read_summary(directory)
    except ConfigurationError as exc:
        return {"summary.json": {"summary": exc.reason, "verified": "a JSON object"}}
    if summary is None:
        return {}
    figures = json_ready(summary_figures(recorded).to_dict())
    figures["table5_violations"] = figures["table5_violations"]["total"]
    verdict = certificate_summary(checks)
    figures["certificate.certified"] = verdict["certified"]
    figures["certificate.failed_checks"] = verdict["failed_checks"]
    out = {}
    for key, verified in figures.items():
        node: Any = summary
        for part in key.split("."):
            node = node.get(part, _MISSING) if isinstance(node, dict) else _MISSING
        if key == "table5_violations" and isinstance(node, dict):
            node = node.get("total", _MISSING)
        out[key] = {"summary": "missing" if node is _MISSING else node, "verified": verified}
    return out


def check_summary_agreement(agreement: Mapping[str, Mapping[str, Any]]) -> Check:
    """Fails when a field of ``summary.json`` differs from its recomputation or is missing."""
    if not agreement:
        detail = {"present": False, "fields": {}, "tolerance": AGREEMENT_TOL}
        return Check("summary_agreement", True, "no summary.json to compare", None, {}, detail)
    diff = {k: v for k, v in agreement.items() if not agrees(v["summary"], v["verified"])}
    detail = {
        "present": True,
        "tolerance": AGREEMENT_TOL,
        "fields": dict(agreement),
        "differing": sorted(diff),
    }
    if not diff:
        summary = f"all {len(agreement)} figures agree with the recomputed ones"
    else:
        shown = [f"{k} {v['summary']!r} (verified {v['verified']!r})" for k, v in diff.items()]
        summary = f"{len(diff)} of {len(agreement)} figures differ: " + ", ".join(shown)
    return Check("summary_agreement", not diff, summary, None, {}, detail)


# --------------------------------------------------------------------------- entry point


def verify_result(directory: str | os.PathLike[str]) -> Certificate:
    """Verify a result directory written by ``swarmpc run`` (module docstring).

    Parameters
    ----------
    directory
        Holds ``scenario.toml`` and ``trajectory.csv`` (``summary.json`` is compared when
        present; ``leader.csv`` is not needed).

    Returns
    -------
    Certificate

    Raises
    ------
    ConfigurationError
        Missing directory, not a result directory, invalid ``scenario.toml``, or a malformed
        ``trajectory.csv`` (the message names the file, row and column).
    """
    directory = result_directory(directory)
    sc = read_scenario(directory)
    rec = read_trajectory(directory / "trajectory.csv", sc)
    checks, recorded = flight_checks(sc, rec.times, rec.states, rec.controls)
    agreement = _summary_agreement(directory, recorded, checks)
    checks.append(check_summary_agreement(agreement))
    return Certificate(
        directory=str(directory),
        scenario=sc.name,
        n_uav=sc.n_uav,
        steps=rec.steps,
        dt=sc.dt,
        checks=tuple(checks),
        summary_agreement=agreement,
    )

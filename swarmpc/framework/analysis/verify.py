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
    hemisphere the segment is first clipped to z >= z_base (below the base plane the half-ball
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
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.metrics import SafetyFigures, intrusion_growth, table5_violations
from swarmpc.framework.analysis.results import (
    atomic_write,
    json_ready,
    read_scenario,
    read_summary,
    read_table,
    result_directory,
)
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.lazy import require
from swarmpc.framework.mission.workspace import KEYS, UNBOUNDED
from swarmpc.obstacles.fcl_geometry import collision_objects, fcl_signed_distance
from swarmpc.obstacles.hemisphere import Hemisphere

#: max |re-simulated - recorded| of any state component (m, m/s, rad) for a match
RESIM_TOL = 1e-6
#: tolerance of the Table 5 bounds and rate limits (the default of ``table5_violations``)
TABLE5_TOL = 1e-6
#: penetration (m) below which a contact is a touch (FCL's accuracy is 1e-7 m)
CLEARANCE_TOL = 1e-6
#: tolerance (m) of the protection-zone and separation counts of ``summary.json`` (metrics.py)
METRICS_TOL = 1e-6
#: equal sub-steps of each step's segment in continuous method 2
SUBSTEPS = 10
#: extra signed-distance evaluations per segment when refining its minimum
REFINE_BUDGET = 64
#: accuracy (m) to which the minimum clearance along a segment is located
MIN_GAP = 1e-3
#: summary.json agrees with a recomputed number within this absolute and relative tolerance
AGREEMENT_TOL = 1e-9

_MISSING: Any = object()

#: check keys in report order, with their titles
CHECK_TITLES = {
    "resimulation": "re-simulation (the model)",
    "table5": "Table 5 bounds and rates",
    "clearance_sampled": "clearance at the samples",
    "protection_zone": "protection zones",
    "separation_sampled": "separation at the samples",
    "clearance_continuous": "clearance along each step",
    "separation_continuous": "separation along each step",
    "workspace": "workspace bounds",
    "summary_agreement": "summary.json agreement",
}
#: the checks of a flight (what ``summary.json``'s certificate holds): all but the comparison
#: with ``summary.json`` itself
FLIGHT_CHECKS = tuple(name for name in CHECK_TITLES if name != "summary_agreement")


# --------------------------------------------------------------------------- certificate


@dataclasses.dataclass(frozen=True)
class Check:
    """Outcome of one check.

    Attributes
    ----------
    name
        Key of :data:`CHECK_TITLES`.
    passed
        The verdict.
    summary
        One line for a human.
    worst
        The worst figure (unit in ``detail["unit"]``), None when there is nothing to measure.
    where
        Where the worst figure happens: ``t`` (s) and ``uav``, and ``obstacle``, ``other`` (a
        UAV), ``state`` or ``constraint``; ``states`` is ``"recorded"`` or ``"resimulated"``.
    detail
        Counts, tolerances and per-obstacle figures.
    """

    name: str
    passed: bool
    summary: str
    worst: float | None
    where: dict[str, Any]
    detail: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite floats become None)."""
        return json_ready(dataclasses.asdict(self))


@dataclasses.dataclass(frozen=True)
class Certificate:
    """The verdict on a result directory: every :class:`Check` and the summary comparison.

    Attributes
    ----------
    directory, scenario
        The result directory and its scenario's name.
    n_uav, steps, dt
        Number of UAVs, recorded steps K and sample period tau (s).
    checks
        In the order of :data:`CHECK_TITLES`.
    summary_agreement
        ``summary.json``'s figures against the ones recomputed here on the recorded flight:
        field -> ``{"summary": ..., "verified": ...}`` (empty without ``summary.json``); the
        check ``summary_agreement`` holds the verdict.
    """

    directory: str
    scenario: str
    n_uav: int
    steps: int
    dt: float
    checks: tuple[Check, ...]
    summary_agreement: dict[str, dict[str, Any]]

    @property
    def passed(self) -> bool:
        """Every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> list[str]:
        """Names of the failed checks."""
        return [c.name for c in self.checks if not c.passed]

    def check(self, name: str) -> Check:
        """The check called ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def summary_agrees(self) -> bool | None:
        """``summary.json`` agrees with the recomputed figures (None without it)."""
        if not self.summary_agreement:
            return None
        return all(_agrees(v["summary"], v["verified"]) for v in self.summary_agreement.values())

    def to_dict(self) -> dict[str, Any]:
        """The certificate as a JSON-ready dict."""
        return {
            "directory": self.directory,
            "scenario": self.scenario,
            "n_uav": self.n_uav,
            "steps": self.steps,
            "dt_s": self.dt,
            "passed": self.passed,
            "failed": self.failed,
            "checks": {c.name: c.to_dict() for c in self.checks},
            "summary_agrees": self.summary_agrees,
            "summary_agreement": json_ready(self.summary_agreement),
        }

    def text(self) -> str:
        """The short human-readable certificate."""
        lines = [
            f"swarmpc verify {self.directory}: scenario {self.scenario!r}, {self.n_uav} UAVs, "
            f"{self.steps} steps of {self.dt:g} s"
        ]
        width = max(len(t) for t in CHECK_TITLES.values())
        for c in self.checks:
            verdict = "PASS" if c.passed else "FAIL"
            lines.append(f"  {verdict}  {CHECK_TITLES[c.name]:<{width}}  {c.summary}")
        if self.passed:
            lines.append(f"CERTIFIED: all {len(self.checks)} checks pass")
        else:
            lines.append(f"NOT CERTIFIED: {len(self.failed)} checks fail: {', '.join(self.failed)}")
        return "\n".join(lines)


def write_certificate(certificate: Certificate, path: str | os.PathLike[str]) -> Path:
    """Write ``certificate`` as JSON to ``path`` (atomically); ConfigurationError if it cannot."""
    out = Path(path)
    try:
        atomic_write(out, json.dumps(certificate.to_dict(), indent=2) + "\n")
    except OSError as exc:
        raise ConfigurationError(
            f"cannot write: {exc.strerror or exc}", "--json", str(out)
        ) from None
    return out


# --------------------------------------------------------------------------- reading


@dataclasses.dataclass(frozen=True)
class RecordedFlight:
    """A recorded flight in array form (UAVs in the scenario's order).

    Attributes
    ----------
    times
        t_k = k tau (s), shape (K + 1,).
    states
        X(k) in the model's state order, shape (K + 1, n_uav, n_x).
    controls
        U(k) applied on [t_k, t_k+1), shape (K, n_uav, n_u).
    """

    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray

    @property
    def steps(self) -> int:
        """Number of recorded steps K."""
        return self.controls.shape[0]


def _cell_number(text: str, column: str, row: int, path: Path) -> float:
    """A finite float from a CSV cell, or ConfigurationError naming file, row and column."""
    where = f"row {row}"
    if text == "":
        raise ConfigurationError(f"column {column}: empty cell", where, str(path))
    try:
        value = float(text)
    except ValueError:
        raise ConfigurationError(
            f"column {column}: not a number: {text!r}", where, str(path)
        ) from None
    if not math.isfinite(value):
        raise ConfigurationError(f"column {column}: must be finite, got {text}", where, str(path))
    return value


def _csv_rows(path: Path, required: Sequence[str]) -> tuple[dict[str, int], list[tuple[int, list]]]:
    """Header index of the ``required`` columns and the non-blank rows with their line
    (:func:`~swarmpc.framework.analysis.results.read_table`)."""
    header, rows = read_table(path, required)
    return {c: header.index(c) for c in required}, rows


_Entries = dict[tuple[int, int], tuple[int, list[float], list[float] | None]]


def _cell(row: list[str], index: dict[str, int], column: str) -> str:
    return row[index[column]] if index[column] < len(row) else ""


def _trajectory_entries(path: Path, scenario: Any) -> _Entries:
    """(k, UAV slot) -> (file line, state, control or None) of every row of the CSV."""
    model, dt = scenario.model, scenario.dt
    names = tuple(scenario.uav_names)
    slot = {n: i for i, n in enumerate(names)}
    scols, ucols = tuple(model.state_names), tuple(model.control_names)
    index, rows = _csv_rows(path, ("t", "uav", *scols, *ucols))
    entries: _Entries = {}
    for line, row in rows:
        where = f"row {line}"
        name = _cell(row, index, "uav")
        if name not in slot:
            raise ConfigurationError(
                f"column uav: unknown UAV {name!r}; scenario.toml has {', '.join(names)}",
                where,
                str(path),
            )
        t = _cell_number(_cell(row, index, "t"), "t", line, path)
        k = round(t / dt)
        if k < 0 or abs(t - k * dt) > 1e-9 * max(1.0, abs(t)):
            raise ConfigurationError(
                f"column t: {t!r} is not a sample time k * dt (dt = {dt} s)", where, str(path)
            )
        if (k, slot[name]) in entries:
            first = entries[(k, slot[name])][0]
            raise ConfigurationError(
                f"duplicate sample t = {t} s of {name} (also on row {first})", where, str(path)
            )
        x = [_cell_number(_cell(row, index, c), c, line, path) for c in scols]
        ucells = [_cell(row, index, c) for c in ucols]
        u = None
        if any(ucells):
            u = [_cell_number(v, c, line, path) for v, c in zip(ucells, ucols, strict=True)]
        entries[(k, slot[name])] = (line, x, u)
    if not entries:
        raise ConfigurationError("no rows", source=str(path))
    return entries


def read_trajectory(path: str | os.PathLike[str], scenario: Any) -> RecordedFlight:
    """Read ``trajectory.csv`` into arrays for ``scenario`` (its UAVs, model and tau).

    Raises
    ------
    ConfigurationError
        Missing column, non-numeric or non-finite cell, unknown UAV, a time that is not a
        sample k tau, a duplicate or missing sample, or an empty control before the last
        sample; the message names the file and the row (file line) and column.
    """
    path = Path(path)
    entries = _trajectory_entries(path, scenario)
    names, dt = tuple(scenario.uav_names), scenario.dt
    ucols = tuple(scenario.model.control_names)
    K = max(k for k, _ in entries)
    X = np.empty((K + 1, len(names), scenario.model.n_x))
    U = np.empty((K, len(names), len(ucols)))
    for k in range(K + 1):
        for i, name in enumerate(names):
            if (k, i) not in entries:
                raise ConfigurationError(
                    f"no row for {name} at t = {k * dt:g} s (every UAV needs samples 0..{K})",
                    source=str(path),
                )
            line, x, u = entries[(k, i)]
            X[k, i] = x
            if k == K:
                continue
            if u is None:
                raise ConfigurationError(
                    f"columns {', '.join(ucols)}: empty control of {name} "
                    "(only the last sample has none)",
                    f"row {line}",
                    str(path),
                )
            U[k, i] = u
    return RecordedFlight(times=dt * np.arange(K + 1), states=X, controls=U)


# --------------------------------------------------------------------------- re-simulation


def resimulate(scenario: Any, controls: np.ndarray) -> np.ndarray:
    """Eq. 3 from the scenario's X(0) under ``controls`` (K, n_uav, n_u): (K + 1, n_uav, n_x)."""
    model, dt = scenario.model, scenario.dt
    X = np.empty((controls.shape[0] + 1, *np.shape(scenario.initial_states)))
    X[0] = scenario.initial_states
    for k in range(controls.shape[0]):
        X[k + 1] = model.step_batch(X[k], controls[k], dt)
    return X


def _where(times: np.ndarray, names: Sequence[str], k: int, i: int, **extra: Any) -> dict:
    return {"t": float(times[k]), "uav": names[i], **extra}


def _at(where: dict[str, Any]) -> str:
    """`` at t = 3.5 s UAV2 (jungle area 1)`` for the one-line summaries."""
    if not where:
        return ""
    who = where["uav"] + (f"-{where['other']}" if "other" in where else "")
    extra = [str(where[k]) for k in ("obstacle", "bound", "state", "constraint") if k in where]
    if where.get("states") == "resimulated":
        extra.append("re-simulated flight")
    return f" at t = {where['t']:.4g} s {who}" + (f" ({', '.join(extra)})" if extra else "")


def check_resimulation(
    scenario: Any, flight: RecordedFlight, resim: np.ndarray, names: Sequence[str]
) -> Check:
    """Compare the recorded states with the re-simulated ones (max abs difference)."""
    state_names = tuple(scenario.model.state_names)
    dev = np.abs(resim - flight.states)  # (K + 1, n, n_x)
    k, i, j = np.unravel_index(int(np.argmax(dev)), dev.shape)
    worst = float(dev[k, i, j])
    where = _where(flight.times, names, k, i, state=state_names[j])
    bad = np.argwhere(dev > RESIM_TOL)
    first = None
    if len(bad):
        fk, fi, fj = bad[0]
        first = _where(flight.times, names, fk, fi, state=state_names[fj])
    passed = bool(worst <= RESIM_TOL)
    summary = f"max deviation {worst:.3g} (tol {RESIM_TOL:g}){_at(where) if worst > 0 else ''}"
    if first is not None:
        summary += f"; first mismatch{_at(first)}"
    detail = {
        "tolerance": RESIM_TOL,
        "samples_off": int(np.sum(np.any(dev > RESIM_TOL, axis=-1))),
        "first_mismatch": first,
        "max_by_state": {s: float(dev[..., q].max()) for q, s in enumerate(state_names)},
        "initial_state": "scenario.toml [[uavs]]",
    }
    return Check("resimulation", passed, summary, worst, where, detail)


# --------------------------------------------------------------------------- state checks


@dataclasses.dataclass(frozen=True)
class _Flight:
    """What the state checks read: one flight (recorded or re-simulated)."""

    label: str
    times: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    pos: np.ndarray  # (K + 1, n, 3)
    names: tuple[str, ...]


def check_table5(scenario: Any, fl: _Flight) -> Check:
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
        where = _where(fl.times, fl.names, k + 1, i, constraint=row_names[r], states=fl.label)
    passed = counts["total"] == 0 and (worst is None or worst <= TABLE5_TOL)
    viol = {k: v for k, v in counts.items() if k != "total" and v}
    summary = f"{counts['total']} violations" + (f" ({_counts(viol)})" if viol else "")
    if worst is not None:
        summary += f"; max row g = {worst:.2g} (g <= 0){_at(where)}"
    detail = {"tolerance": TABLE5_TOL, "violations": counts, "unit": "row unit (m/s, m/s^2, rad)"}
    return Check("table5", bool(passed), summary, worst, where, detail)


def _counts(d: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in d.items())


def _in_frame(o: Any, pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Positions (K + 1, n, 3) in the frame of obstacle ``o`` (a moving obstacle translates by
    velocity * t; both motions are linear within a step, so segments stay segments)."""
    if not getattr(o, "moving", False):
        return pos
    return pos - np.asarray(o.velocity) * np.asarray(times, dtype=float)[:, None, None]


def _fcl_distances(obstacles: Sequence[Any], pos: np.ndarray, times: np.ndarray) -> np.ndarray:
    """FCL signed distance of positions (K + 1, n, 3) at ``times`` (K + 1,) to every obstacle
    where it is at that time: (n_obs, K + 1, n)."""
    if not obstacles:
        return np.empty((0, *pos.shape[:-1]))
    return np.stack([fcl_signed_distance(o, _in_frame(o, pos, times)) for o in obstacles])


def _contract_tolerance_detail(scenario: Any) -> dict[str, float]:
    """The tolerance rule of :func:`_contract_tolerance` for the JSON detail."""
    return {"base": CLEARANCE_TOL, "per_step": float(scenario.mpc.feasibility_tolerance)}


def _contract_tolerance(scenario: Any, n_samples: int) -> np.ndarray:
    """Tolerance (m) at samples k = 0..n-1: CLEARANCE_TOL + k * feasibility_tolerance."""
    return CLEARANCE_TOL + np.arange(n_samples) * float(scenario.mpc.feasibility_tolerance)


def check_clearance_sampled(scenario: Any, fl: _Flight, sd: np.ndarray) -> Check:
    """Minimum FCL clearance at the samples and collisions (distance < -CLEARANCE_TOL)."""
    obs = scenario.obstacles
    if not len(obs):
        return Check("clearance_sampled", True, "no obstacles", None, {}, {"collisions": 0})
    j, k, i = np.unravel_index(int(np.argmin(sd)), sd.shape)
    worst = float(sd[j, k, i])
    where = _where(fl.times, fl.names, k, i, obstacle=obs[j].name, states=fl.label)
    collisions = int(np.sum(sd < -CLEARANCE_TOL))
    summary = f"min {worst + 0.0:.3f} m{_at(where)}; {collisions} collisions"
    detail = {
        "unit": "m",
        "tolerance": CLEARANCE_TOL,
        "collisions": collisions,
        "by_obstacle_m": {o.name: float(sd[q].min()) for q, o in enumerate(obs)},
    }
    return Check("clearance_sampled", collisions == 0, summary, worst, where, detail)


def check_protection_zone(scenario: Any, fl: _Flight, sd: np.ndarray) -> Check:
    """Protection-zone intrusions; an intrusion may not grow beyond the initial one."""
    rp = float(scenario.mpc.protection_radius)
    obs = scenario.obstacles
    K1 = fl.pos.shape[0]
    tol = _contract_tolerance(scenario, K1)[None, 1:, None]
    depth = intrusion_growth(sd, rp)  # metrics.py's rule: (n_obs, K, n), m
    inside = sd[:, 1:] < rp
    detail = {
        "unit": "m",
        "protection_radius_m": rp,
        "intrusions": int(np.sum(sd < rp - METRICS_TOL)),
        "growth_samples_metrics_rule": int(np.sum(depth > METRICS_TOL)),
        "growth_samples_beyond_tolerance": int(np.sum(depth > tol)),
        "tolerance_m": _contract_tolerance_detail(scenario),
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
    where = _where(fl.times, fl.names, k + 1, i, obstacle=obs[j].name, states=fl.label)
    n_beyond = detail["growth_samples_beyond_tolerance"]
    growth = f"max growth {worst:.3g} m{_at(where)}" if worst > 0 else "no growth"
    summary = (
        f"{detail['intrusions']} samples within R^p = {rp:g} m, "
        f"{n_beyond} deeper than at the start; {growth}"
    )
    return Check("protection_zone", n_beyond == 0, summary, worst, where, detail)


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def check_separation_sampled(scenario: Any, fl: _Flight) -> Check:
    """Distance between every pair of UAVs at every sample (>= 2 R^p)."""
    rp = float(scenario.mpc.protection_radius)
    a, b = _pairs(fl.pos.shape[1])
    if not len(a):
        return Check("separation_sampled", True, "one UAV", None, {}, {"violations": 0})
    d = np.linalg.norm(fl.pos[:, a] - fl.pos[:, b], axis=-1)  # (K + 1, pairs)
    k, p = np.unravel_index(int(np.argmin(d)), d.shape)
    worst = float(d[k, p])
    where = _where(fl.times, fl.names, k, a[p], other=fl.names[b[p]], states=fl.label)
    tol = _contract_tolerance(scenario, d.shape[0])[:, None]
    n_bad = int(np.sum(d < 2 * rp - tol))
    summary = f"min {worst:.3f} m (2 R^p = {2 * rp:g} m){_at(where)}; {n_bad} violations"
    detail = {
        "unit": "m",
        "required_m": 2 * rp,
        "violations": n_bad,
        "violations_metrics_rule": int(np.sum(d < 2 * rp - METRICS_TOL)),
        "tolerance_m": _contract_tolerance_detail(scenario),
    }
    return Check("separation_sampled", n_bad == 0, summary, worst, where, detail)


# --------------------------------------------------------------------------- continuous


def _is_convex(obstacle: Any) -> bool:
    """The obstacle declares a convex solid (``Obstacle.convex``: its signed distance is a
    convex function along a line); False when it does not say (a plugin, a wall with
    openings)."""
    return bool(getattr(obstacle, "convex", False))


def _interval_bounds(s: np.ndarray, f: np.ndarray, length: float, convex: bool) -> np.ndarray:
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


def _search_segment(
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
        lb = _interval_bounds(s, f, length, convex)
        j = int(np.argmin(lb))
        if f.min() < -CLEARANCE_TOL or lb[j] >= max(f.min() - MIN_GAP, -CLEARANCE_TOL):
            break
        if (s[j + 1] - s[j]) * length <= CLEARANCE_TOL:
            break
        sm = 0.5 * (s[j] + s[j + 1])
        fm = fcl_signed_distance(obstacle, (p0 + sm * d)[None])[0]
        s, f = np.insert(s, j + 1, sm), np.insert(f, j + 1, fm)
    lb = _interval_bounds(s, f, length, convex)
    q = int(np.argmin(f))
    return float(f[q]), float(s[q]), float(lb.min()) if len(lb) else float(f[q])


def _ccd_contact(fcl: Any, obstacle: Any, p0: np.ndarray, p1: np.ndarray) -> float | None:
    """``fcl.continuousCollide`` of a point moving p0 -> p1: first contact s in [0, 1] or None.

    A hemisphere's segment is clipped to z >= z_base first (see the module docstring); an
    obstacle of several FCL pieces gives the earliest contact with any of them.
    """
    s_lo, s_hi = 0.0, 1.0
    if isinstance(obstacle, Hemisphere):
        zb, z0, z1 = float(obstacle.z), float(p0[2]), float(p1[2])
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


def _t_within(fl: _Flight, k: int, s: float) -> float:
    return float(fl.times[k] + s * (fl.times[k + 1] - fl.times[k]))


def _subsample_obstacle(
    acc: _Continuous, fl: _Flight, o: Any, sd: np.ndarray, grid: np.ndarray
) -> None:
    """Method 2 on every segment of one obstacle that can hold the minimum or a penetration."""
    pos = _in_frame(o, fl.pos, fl.times)
    P0, P1 = pos[:-1], pos[1:]
    L = np.linalg.norm(P1 - P0, axis=-1)
    lb = np.minimum(np.minimum(sd[:-1], sd[1:]), 0.5 * (sd[:-1] + sd[1:] - L))  # (K, n)
    threshold = max(float(sd.min()), -CLEARANCE_TOL)
    convex = _is_convex(o)
    acc.by_obstacle[o.name] = float(sd.min())
    for k, i in np.argwhere(lb < threshold):
        fmin, smin, lb[k, i] = _search_segment(o, P0[k, i], P1[k, i], grid, convex)
        acc.segments_searched += 1
        acc.subsample_collisions += int(fmin < -CLEARANCE_TOL)
        _record_minimum(acc, fl, o, int(k), int(i), fmin, smin)
    k, i = np.unravel_index(int(np.argmin(lb)), lb.shape)
    acc.lower_by_obstacle[o.name] = float(lb[k, i])
    if lb[k, i] < acc.lower_bound:
        acc.lower_bound = float(lb[k, i])
        acc.lower_where = {"step_t": float(fl.times[k]), "uav": fl.names[i], "obstacle": o.name}


def _record_minimum(
    acc: _Continuous, fl: _Flight, o: Any, k: int, i: int, fmin: float, smin: float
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


def _ccd_obstacle(fcl: Any, acc: _Continuous, fl: _Flight, o: Any, sd: np.ndarray) -> None:
    """Method 1 on the segments of one obstacle that can touch it (broad phase: end-point
    Lipschitz bound <= CLEARANCE_TOL); contacts are confirmed by the FCL distance."""
    convex = _is_convex(o)
    pos = _in_frame(o, fl.pos, fl.times)
    L = np.linalg.norm(pos[1:] - pos[:-1], axis=-1)
    near = 0.5 * (sd[:-1] + sd[1:] - L) <= CLEARANCE_TOL  # (K, n)
    acc.ccd_segments += int(near.sum())
    for k, i in np.argwhere(near):
        p0, p1 = pos[k, i], pos[k + 1, i]
        sc = _ccd_contact(fcl, o, p0, p1)
        if sc is None:
            continue
        acc.ccd_contacts += 1
        grid = sc + (1.0 - sc) * np.linspace(0.0, 1.0, SUBSTEPS + 1)
        fmin, smin, _ = _search_segment(o, p0, p1, grid, convex)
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


def check_clearance_continuous(scenario: Any, fl: _Flight, sd: np.ndarray) -> Check:
    """Clearance along every step's segment: FCL continuous collision and sub-sampling."""
    obs = scenario.obstacles
    if not len(obs) or fl.pos.shape[0] < 2:
        empty = {"penetrating_steps": 0, "deepest_penetration_m": 0.0, "by_obstacle_m": {}}
        return Check("clearance_continuous", True, "nothing to check", None, {}, empty)
    fcl = require("fcl")
    acc = _Continuous()
    j, k, i = np.unravel_index(int(np.argmin(sd)), sd.shape)  # a sample is on a segment too
    acc.worst = float(sd[j, k, i])
    acc.where = _where(fl.times, fl.names, k, i, obstacle=obs[j].name, states=fl.label)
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
        f"min {worst + 0.0:.3f} m{_at(acc.where)}, certified >= {acc.lower_bound:.2g} m; "
        f"{n_through} steps through an obstacle (deepest {deepest:.3f} m); "
        f"FCL CCD: {acc.ccd_collisions} penetrations, "
        f"{acc.ccd_contacts - acc.ccd_collisions} touches"
    )
    if acc.ccd_first is not None:
        summary += f", first{_at(acc.ccd_first)}"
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


def _pair_ccd_contacts(fcl: Any, fl: _Flight, radius: float, steps: np.ndarray) -> np.ndarray:
    """Per step (k, pair) of ``steps``: whether ``fcl.continuousCollide`` finds UAV b inside
    the sphere of ``radius`` around UAV a, both translating (bool, (len(steps),))."""
    a, b = _pairs(fl.pos.shape[1])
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


def check_separation_continuous(scenario: Any, fl: _Flight) -> Check:
    """Closed-form minimum distance of every pair along every step (>= 2 R^p)."""
    rp = float(scenario.mpc.protection_radius)
    need = 2.0 * rp
    a, b = _pairs(fl.pos.shape[1])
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
    tol = _contract_tolerance(scenario, fl.pos.shape[0])[1:, None]
    bad = dmin < need - tol
    n_bad = int(np.sum(bad))
    near = np.argwhere(dmin < need)  # broad phase: a contact needs dmin < 2 R^p
    hit = _pair_ccd_contacts(require("fcl"), fl, need, near)
    ccd = int(np.sum(hit))
    must = bad[near[:, 0], near[:, 1]]
    touches = int(np.sum(hit & ~must))  # FCL contacts within the tolerance
    summary = (
        f"min {worst:.3f} m (2 R^p = {need:g} m){_at(where)}; {n_bad} below 2 R^p "
        f"(FCL CCD: {ccd - touches} contacts, {touches} touches within the tolerance)"
    )
    detail = {
        "unit": "m",
        "required_m": need,
        "steps_below": n_bad,
        "tolerance_m": _contract_tolerance_detail(scenario),
        "fcl_ccd_steps": len(near),
        "fcl_ccd_contacts": ccd,
        "fcl_ccd_touches": touches,
        "fcl_agrees": bool(np.all(hit[must])),
    }
    return Check("separation_continuous", n_bad == 0, summary, worst, where, detail)


#: the sides of :meth:`Workspace.row` as ``[workspace]`` keys, and what they are
_SIDE_NAMES = {
    "x_min_m": "x_min",
    "x_max_m": "x_max",
    "y_min_m": "y_min",
    "y_max_m": "y_max",
    "z_min_m": "the ground",
    "z_max_m": "the ceiling",
}


def check_workspace(scenario: Any, fl: _Flight) -> Check:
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
    where = _where(fl.times, fl.names, k, i, bound=keys[q], states=fl.label)
    tol = _contract_tolerance(scenario, fl.pos.shape[0])[None, 1:, None]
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
        "tolerance_m": _contract_tolerance_detail(scenario),
        "by_bound_m": {key: float(margins[j].min()) for j, key in enumerate(keys)},
        "along_steps": "margins are affine along a segment: the samples hold every minimum",
    }
    bound = float(ws.row()[KEYS.index(keys[q])])
    summary = (
        f"min margin {worst + 0.0:.3f} m to {_SIDE_NAMES[keys[q]]} "
        f"(workspace.{keys[q]} = {bound:g} m){_at(where)}; {outside} samples outside, "
        f"{detail['zone_intrusions']} within R^p = {rp:g} m, {n_beyond} deeper than at the start"
    )
    return Check("workspace", outside == 0 and n_beyond == 0, summary, worst, where, detail)


def state_checks(scenario: Any, fl: _Flight) -> list[Check]:
    """Every check of one flight except the re-simulation, in report order."""
    sd = _fcl_distances(scenario.obstacles, fl.pos, fl.times)  # (n_obs, K + 1, n)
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


def _flight(label: str, scenario: Any, times: np.ndarray, X: np.ndarray, U: np.ndarray) -> _Flight:
    pos = X[..., list(scenario.model.position_indices)]
    return _Flight(label, times, X, U, pos, tuple(scenario.uav_names))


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


def _agrees(a: Any, b: Any) -> bool:
    """Equal JSON values; numbers within :data:`AGREEMENT_TOL` (absolute and relative)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=AGREEMENT_TOL, abs_tol=AGREEMENT_TOL)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_agrees(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_agrees(x, y) for x, y in zip(a, b, strict=True))
    return a == b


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
    diff = {k: v for k, v in agreement.items() if not _agrees(v["summary"], v["verified"])}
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

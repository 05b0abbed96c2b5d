"""The verdict of ``swarmpc verify``: one :class:`Check` per property, a :class:`Certificate`
per result directory, and the tolerances they are judged with (what each check measures is
the docstring of :mod:`swarmpc.framework.analysis.verify`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.results import atomic_write, json_ready
from swarmpc.framework.core.errors import ConfigurationError

#: max |re-simulated - recorded| of any state component (m, m/s, rad) for a match
RESIM_TOL = 1e-6
#: tolerance of the Table 5 bounds and rate limits (the default of ``table5_violations``)
TABLE5_TOL = 1e-6
#: penetration (m) below which a contact is a touch (FCL's accuracy is 1e-7 m)
CLEARANCE_TOL = 1e-6
#: tolerance (m) of the protection-zone and separation counts of ``summary.json`` (metrics.py)
METRICS_TOL = 1e-6
#: summary.json agrees with a recomputed number within this absolute and relative tolerance
AGREEMENT_TOL = 1e-9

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


def agrees(a: Any, b: Any) -> bool:
    """Equal JSON values; numbers within :data:`AGREEMENT_TOL` (absolute and relative)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=AGREEMENT_TOL, abs_tol=AGREEMENT_TOL)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(agrees(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(agrees(x, y) for x, y in zip(a, b, strict=True))
    return a == b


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
        return all(agrees(v["summary"], v["verified"]) for v in self.summary_agreement.values())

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

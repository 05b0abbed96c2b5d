"""``swarmpc run`` and ``swarmpc plot``."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.figures import draw_figures
from swarmpc.framework.analysis.results import read_summary, write_results
from swarmpc.framework.control.simulator import simulate
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_integer
from swarmpc.framework.io.scenario import load_scenario

log = logging.getLogger(__name__)


class _Progress:
    """A one-line progress bar with ETA on stderr (only when stderr is a terminal)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()

    def __call__(self, k: int, _run: Any) -> None:
        if not self.enabled:
            return
        done = k + 1
        el = time.perf_counter() - self.t0
        eta = el / done * (self.total - done)
        bar = "#" * int(30 * done / self.total)
        sys.stderr.write(f"\r[{bar:<30}] {done}/{self.total} steps, ETA {eta:5.1f} s")
        if done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _m(value: float | None) -> str:
    """``1.234 m`` (``0.000 m`` for a rounded negative zero), ``n/a`` for None."""
    if value is None:
        return "n/a"
    text = f"{value:.3f}"
    return ("0.000" if text == "-0.000" else text) + " m"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def summary_line(summary: Mapping[str, Any], out: Path | str) -> str:
    """The one line ``swarmpc run`` prints, from the run's ``summary.json``.

    Every safety figure is the one ``swarmpc verify`` recomputes (the continuous checks along
    each step, :func:`swarmpc.framework.analysis.verify.summary_figures`); the line ends with the
    certificate's verdict, ``CERTIFIED`` or ``NOT CERTIFIED`` (after the failed checks)::

        paper: 200 steps with apcmpio in 49.2 s (first step 0.9 s, incl. the kernels compiled or
        loaded from the disk cache) -> runs/paper-apcmpio; final formation error 0.07 m; 0 steps
        through an obstacle (0 samples inside, deepest 0.000 m), min clearance along steps 0.000
        m (samples 0.000 m); 6 protection-zone intrusions (0 deeper than at the start); min
        separation along steps 4.008 m (samples 4.149 m); workspace unbounded; Table 5
        violations 0; safety layer: 5 manoeuvres, 0 uncertified steps; CERTIFIED

    (one line; wrapped here). Lengths in m, times in s.
    """
    cert = summary["certificate"]
    if summary.get("clearance_by_obstacle_m"):
        obstacles = (
            f"{_plural(summary['collisions'], 'step')} through an obstacle "
            f"({summary['collisions_at_samples']} samples inside, deepest "
            f"{_m(summary['deepest_penetration_m'])}), min clearance along steps "
            f"{_m(summary['min_clearance_m'])} "
            f"(samples {_m(summary['min_clearance_at_samples_m'])}); "
            f"{summary['protection_zone_intrusions']} protection-zone intrusions "
            f"({summary['intrusion_growth_after_start']} deeper than at the start)"
        )
    else:
        obstacles = "no obstacles"
    if summary.get("min_separation_along_steps_m") is not None:
        separation = (
            f"min separation along steps {_m(summary['min_separation_along_steps_m'])} "
            f"(samples {_m(summary['min_separation_m'])})"
        )
    else:
        separation = "one UAV"
    if summary.get("workspace_min_margin_m") is None:
        workspace = "workspace unbounded"
    else:
        workspace = (
            f"workspace min margin {_m(summary['workspace_min_margin_m'])}, "
            f"{summary['workspace_violations']} samples outside, "
            f"{summary['workspace_zone_intrusions']} within R^p"
        )
    sl = summary.get("safety_layer") or {}
    layer = (
        f"safety layer: {sl.get('manoeuvres', 0)} manoeuvres, "
        f"{sl.get('uncertified', 0)} uncertified steps"
    )
    hold = summary.get("leader_hold")
    if hold and hold.get("t_hold_s") is not None:
        layer += f"; leader held on a circle from t = {hold['t_hold_s']:g} s (path blocked)"
    elif hold:
        layer += f"; leader's path blocked at t = {hold['t_blocked_s']:g} s, no holding circle"
    verdict = (
        "CERTIFIED"
        if cert["certified"]
        else f"failed: {', '.join(cert['failed_checks'])}; NOT CERTIFIED"
    )
    return (
        f"{summary['scenario']}: {summary['steps']} steps with {summary['solver']} in "
        f"{summary['wall_time_s']:.1f} s (first step {summary['first_step_s']:.1f} s, incl. the "
        f"kernels compiled or loaded from the disk cache) -> {out}; final formation error "
        f"{summary['formation_error_xy_final_m']:.2f} m; {obstacles}; {separation}; {workspace}; "
        f"Table 5 violations {summary['table5_violations']['total']}; {layer}; {verdict}"
    )


def cmd_run(args: Any) -> int:
    """Run the closed loop and write the result directory."""
    sc = load_scenario(args.scenario, args.set)
    solver_name = args.solver or sc.solver_name
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}-{solver_name}"
    progress = _Progress(sc.n_steps, not args.quiet)
    check_integer(args.workers, "--workers", 1)
    run = simulate(
        sc, solver_name=solver_name, seed=args.seed, on_step=progress, workers=args.workers
    )
    write_results(run, out)
    if not args.no_figures:
        draw_figures(out)
    summary = read_summary(out)
    print(summary_line(summary, out))
    if run.interrupted:
        print(
            f"interrupted after {run.steps_done} steps; the completed steps are in {out}",
            file=sys.stderr,
        )
        return 130
    return 0


def cmd_plot(args: Any) -> int:
    """Redraw the figures of a result directory."""
    d = Path(args.directory)
    if not (d / "trajectory.csv").is_file():
        raise ConfigurationError("not a result directory (no trajectory.csv)", str(d))
    paths = draw_figures(d, formats=("png", "svg") if args.svg else ("png",))
    for p in paths:
        print(p)
    return 0

"""``swarmpc run`` and ``swarmpc plot``."""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import Any

from swarmpc.framework.errors import ConfigurationError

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


def cmd_run(args: Any) -> int:
    """Run the closed loop and write the result directory."""
    from swarmpc.framework.results import write_results
    from swarmpc.framework.scenario import load_scenario
    from swarmpc.framework.simulator import simulate

    sc = load_scenario(args.scenario, args.set)
    solver_name = args.solver or sc.solver_name
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}-{solver_name}"
    progress = _Progress(sc.n_steps, not args.quiet)
    if args.workers < 1:
        raise ConfigurationError(f"must be an integer >= 1, got {args.workers}", "--workers")
    run = simulate(
        sc, solver_name=solver_name, seed=args.seed, on_step=progress, workers=args.workers
    )
    write_results(run, out, figures=not args.no_figures)
    m = run.steps_done
    import json

    summary = json.loads((out / "summary.json").read_text())
    print(
        f"{sc.name}: {m} steps with {solver_name} in {run.wall_time:.1f} s "
        f"(first step {run.first_step_time:.1f} s, incl. compilation); "
        f"min separation {summary['min_separation_m']:.2f} m, "
        f"min clearance {summary['min_clearance_m']:.2f} m, "
        f"Table 5 violations {summary['table5_violations']['total']}, "
        f"final formation error {summary['formation_error_xy_final_m']:.2f} m -> {out}"
    )
    if run.interrupted:
        print(f"interrupted after {m} steps; the completed steps are in {out}", file=sys.stderr)
        return 130
    return 0


def cmd_plot(args: Any) -> int:
    """Redraw the figures of a result directory."""

    from swarmpc.framework.figures import draw_figures

    d = Path(args.directory)
    if not (d / "trajectory.csv").is_file():
        raise ConfigurationError("not a result directory (no trajectory.csv)", str(d))
    paths = draw_figures(d, formats=("png", "svg") if args.svg else ("png",))
    for p in paths:
        print(p)
    return 0

"""The paper's figures (section 5, Figs. 9-20) redrawn from the files of a result directory.

Only the files of the directory are read, so ``swarmpc plot DIR`` can redraw a finished run:

* ``trajectory.csv`` - one row per UAV per sample (states, controls, references, solver data);
* ``leader.csv`` - the virtual leader's states;
* ``scenario.toml`` - the resolved scenario, read as a raw TOML table
  (:func:`~swarmpc.framework.analysis.results.read_scenario_table`: obstacles,
  sample period, formation change times), independently of the scenario validator; its
  ``[model]`` table builds the registered motion model, which gives the bounds drawn and, for
  a model whose states are not the paper's ``v, psi, lambda``, the horizontal speed, heading
  and vertical speed drawn (:meth:`~swarmpc.framework.core.protocols.MotionModel.kinematic_state`);
* ``summary.json`` (optional) - kept in :attr:`Result.summary`, not drawn.

Every figure is a function taking a loaded :class:`Result` and returning a
:class:`matplotlib.figure.Figure` (see :data:`FIGURES`); :func:`draw_figures` loads a directory
and writes them all into ``DIR/figures/``. matplotlib is imported lazily, with the Agg backend.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.columns import (  # noqa: F401  (TRAJECTORY_COLUMNS: public here too)
    COMMON_COLUMNS,
    LEADER_COLUMNS,
    TRAJECTORY_COLUMNS,
)
from swarmpc.framework.analysis.results import read_columns, read_scenario_table, read_summary
from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import ConfigurationError, PluginError
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.io.sections import DEFAULT_MODEL
from swarmpc.framework.mission.workspace import KEYS as WORKSPACE_KEYS

__all__ = [
    "FIGURES",
    "Limits",
    "ObstacleSpec",
    "Result",
    "ScenarioInfo",
    "Track",
    "along_track_distance",
    "draw_figures",
    "finite_difference",
    "load_result",
    "closest_approach",
    "plot_errors",
    "plot_horizon",
    "plot_rates",
    "plot_section_view",
    "plot_solve_time",
    "plot_states",
    "plot_top_view",
    "plot_view_3d",
    "save_figure",
    "uav_colour",
]

#: the kinematic columns the state figures draw (the paper model's own state columns)
KINEMATIC_COLUMNS = ("v", "psi", "lambda")
_TEXT_COLUMNS = ("uav", "solver", "status", "safety")
#: UAV1..UAV6 as in the paper; further UAVs cycle through the extra colours
UAV_COLOURS = ("purple", "tab:cyan", "blue", "red", "green", "magenta")
_EXTRA_COLOURS = ("tab:orange", "tab:brown", "tab:olive", "tab:pink", "black", "tab:gray")
LEADER_STYLE: dict[str, Any] = {"color": "grey", "linestyle": "--", "linewidth": 1.2}
#: period (s) of the formation snapshots of Fig. 9
SNAPSHOT_PERIOD = 6.0
#: horizontal position error (m) below which a slot counts as formed (Fig. 19)
FORMED_THRESHOLD = 1.0
#: height (m) above the highest trajectory point where tall obstacles are clipped (Fig. 11)
CLIP_MARGIN = 20.0
FORMATS = ("png", "svg", "pdf")
_MPC_DEFAULTS = {
    f.name: f.default
    for f in dataclasses.fields(MPCSettings)
    if f.name in ("horizon_long", "horizon_short", "protection_radius")
}
#: the bounds of :attr:`ScenarioInfo.workspace` without a ``[workspace]`` section
WORKSPACE_UNBOUNDED = (-math.inf, math.inf, -math.inf, math.inf, -math.inf, math.inf)
#: how the workspace bounds are drawn (ground and ceiling lines, horizontal box)
WORKSPACE_STYLE: dict[str, Any] = {"color": "saddlebrown", "linestyle": "-", "linewidth": 1.6}


# --------------------------------------------------------------------------- loaded data


@dataclasses.dataclass(frozen=True)
class ObstacleSpec:
    """Geometry of one ``[[obstacles]]`` table, as needed for drawing (SI units).

    ``z`` is the centre (sphere) or base (hemisphere) altitude; ``height`` is a cylinder's
    height (``inf`` for a thunderstorm). Plugin kinds keep whichever keys they share. Boxes
    and walls are drawn from their solid ``pieces``, each ``(x, y, a, b, yaw, z_min, z_max)``
    (a rectangle of half widths a, b around (x, y), turned by yaw (rad, measured like psi),
    from z_min to z_max); their ``x``, ``y``, ``radius`` and ``height`` are the centre, the
    circumscribed radius and the top of the pieces.
    """

    kind: str
    name: str
    x: float
    y: float
    z: float = 0.0
    radius: float = math.nan
    height: float = math.inf
    #: constant velocity (m/s) of a moving obstacle; the geometry above is the one at t = 0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: solid pieces of a box or wall (see above); empty for the other kinds
    pieces: tuple[tuple[float, ...], ...] = ()

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def at(self, t: float) -> ObstacleSpec:
        """The obstacle at time ``t`` (s)."""
        vx, vy, vz = self.velocity
        pieces = tuple(
            (px + vx * t, py + vy * t, a, b, yaw, z0 + vz * t, z1 + vz * t)
            for px, py, a, b, yaw, z0, z1 in self.pieces
        )
        return dataclasses.replace(
            self, x=self.x + vx * t, y=self.y + vy * t, z=self.z + vz * t, pieces=pieces
        )


@dataclasses.dataclass(frozen=True)
class Limits:
    """Table 5 bounds and rate limits (m/s, m/s^2; ``dpsi_max`` in rad/s); NaN where the
    motion model has no such limit (nothing drawn)."""

    v_min: float
    v_max: float
    lambda_min: float
    lambda_max: float
    dv_max: float
    dpsi_max: float
    dlambda_max: float


@dataclasses.dataclass(frozen=True)
class ScenarioInfo:
    """What the figures need from ``scenario.toml``."""

    name: str
    dt: float
    uav_names: tuple[str, ...]
    obstacles: tuple[ObstacleSpec, ...]
    limits: Limits
    change_times: tuple[float, ...]
    #: the motion model of ``[model]`` (a registered model instance)
    model: Any
    horizon_long: int
    horizon_short: int
    protection_radius: float
    #: ``[workspace]`` bounds ``(x_min, x_max, y_min, y_max, z_min, z_max)`` (m; inf: none)
    workspace: tuple[float, ...] = WORKSPACE_UNBOUNDED


@dataclasses.dataclass(frozen=True)
class Track:
    """Time series of one UAV (or of the leader): column name -> array, sorted by time.

    Numeric columns are float arrays with NaN for empty cells (the controls of the last
    sample); ``solver`` and ``status`` are string arrays.
    """

    name: str
    columns: Mapping[str, np.ndarray]

    def __getitem__(self, column: str) -> np.ndarray:
        return self.columns[column]

    @property
    def t(self) -> np.ndarray:
        """Sample times (s)."""
        return self.columns["t"]


@dataclasses.dataclass(frozen=True)
class Result:
    """A loaded result directory: UAV tracks in slot order, the leader, the scenario."""

    directory: Path
    scenario: ScenarioInfo
    uavs: tuple[Track, ...]
    leader: Track
    summary: Mapping[str, Any]

    @property
    def solver(self) -> str:
        """The solver named in the trajectory (first non-empty cell), or ``""``."""
        for track in self.uavs:
            names = [s for s in track["solver"] if s]
            if names:
                return names[0]
        return ""


def _as_array(name: str, cells: Sequence[str], path: Path) -> np.ndarray:
    if name in _TEXT_COLUMNS:
        return np.array(cells, dtype=str)
    try:
        return np.array([float(c) if c else math.nan for c in cells], dtype=float)
    except ValueError as exc:
        raise ConfigurationError(f"column {name}: {exc}", source=str(path)) from exc


def _tracks(path: Path, columns: dict[str, list[str]], key: str | None) -> dict[str, Track]:
    """Split a table into one time-sorted :class:`Track` per value of column ``key``."""
    arrays = {c: _as_array(c, v, path) for c, v in columns.items()}
    keys = arrays[key] if key else np.full(len(arrays["t"]), "leader")
    out: dict[str, Track] = {}
    for name in dict.fromkeys(keys.tolist()):
        idx = np.flatnonzero(keys == name)
        idx = idx[np.argsort(arrays["t"][idx], kind="stable")]
        cols = {c: a[idx] for c, a in arrays.items() if c != key}
        out[name] = Track(name, cols)
    return out


def _workspace_bounds(table: Any) -> tuple[float, ...]:
    """``[workspace]`` as 6 floats in :data:`WORKSPACE_KEYS` order (a missing side: inf)."""
    if not isinstance(table, Mapping):
        return WORKSPACE_UNBOUNDED
    return tuple(
        float(table.get(key, default))
        for key, default in zip(WORKSPACE_KEYS, WORKSPACE_UNBOUNDED, strict=True)
    )


#: obstacle kinds drawn from their solid pieces: kind -> "module:Class" with drawing_pieces()
PIECE_KINDS = {"box": "swarmpc.obstacles.box:Box", "wall": "swarmpc.obstacles.wall:Wall"}


def _with_pieces(spec: ObstacleSpec, row: Any, index: int) -> ObstacleSpec:
    """A box's or wall's spec with its solid pieces (unchanged for other kinds, or when the
    table does not build: the figures do not validate)."""
    target = PIECE_KINDS.get(spec.kind)
    if target is None or not isinstance(row, Mapping):
        return spec
    module, cls_name = target.split(":")
    cls = getattr(importlib.import_module(module), cls_name)
    table = {k: v for k, v in row.items() if k != "velocity_mps"}
    try:
        pieces = cls.from_config(table, f"obstacles[{index}]").drawing_pieces()
    except (ConfigurationError, TypeError, ValueError):
        return spec
    corners = np.concatenate([_piece_corners(pc) for pc in pieces])
    centre = corners.mean(axis=0)
    radius = float(np.max(np.linalg.norm(corners - centre, axis=1)))
    return dataclasses.replace(
        spec,
        x=float(centre[0]),
        y=float(centre[1]),
        z=min(pc[5] for pc in pieces),
        radius=radius,
        height=max(pc[6] for pc in pieces),
        pieces=tuple(tuple(float(v) for v in pc) for pc in pieces),
    )


def _piece_corners(piece: Sequence[float]) -> np.ndarray:
    """Footprint corners (4, 2) (m) of a piece ``(x, y, a, b, yaw, z_min, z_max)``."""
    x, y, a, b, yaw = piece[:5]
    ex = np.array([math.cos(yaw), -math.sin(yaw)])
    ey = np.array([math.sin(yaw), math.cos(yaw)])
    c = np.array([x, y])
    return np.array(
        [c + sa * a * ex + sb * b * ey for sa, sb in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    )


def _model(table: Any, path: Path) -> Any:
    """The registered motion model of a ``[model]`` table (kind ``semi_decoupled`` when
    absent, the scenario format's default)."""
    table = dict(table) if isinstance(table, Mapping) else {}
    kind = str(table.get("kind", DEFAULT_MODEL))
    try:
        return registry.models.get(kind).from_config(table, "model")
    except (ConfigurationError, PluginError) as exc:
        raise ConfigurationError(f"[model]: {exc}", source=str(path)) from None


def _limits(model: Any) -> Limits:
    """What the state and rate figures draw as bounds: the paper model's Table 5 bounds and
    rate limits; for another model its speed bounds only (rates NaN)."""
    nan = math.nan
    (v_lo, v_hi), (l_lo, l_hi) = (b or (nan, nan) for b in model.speed_bounds())
    rates = (nan if r is None else float(r) for r in model.rate_limits())
    return Limits(v_lo, v_hi, l_lo, l_hi, *rates)


def _with_kinematics(track: Track, model: Any) -> Track:
    """The track with the columns ``v, psi, lambda`` (horizontal speed, heading unwrapped,
    vertical speed) computed from its state columns by the model's ``kinematic_state``, when
    the file does not hold them (a model other than the paper's)."""
    if all(c in track.columns for c in KINEMATIC_COLUMNS):
        return track
    X = np.column_stack([track[c] for c in model.state_names])
    kin = np.array([model.kinematic_state(x) for x in X]).reshape(len(X), 6)
    cols = dict(track.columns)
    cols["v"], cols["psi"], cols["lambda"] = kin[:, 2], np.unwrap(kin[:, 3]), kin[:, 5]
    return Track(track.name, cols)


def _scenario_info(path: Path) -> ScenarioInfo:
    """What drawing needs of ``scenario.toml`` (no validation beyond that)."""
    raw = read_scenario_table(path.parent)
    model = _model(raw.get("model", {}), path)
    mpc = {**_MPC_DEFAULTS, **raw.get("mpc", {})}
    scen = raw.get("scenario", {})
    uavs = raw.get("uavs", [])
    starts = sorted(float(p["t_start_s"]) for p in raw.get("formation", []) if "t_start_s" in p)
    obstacles = []
    for i, row in enumerate(raw.get("obstacles", [])):
        kind = str(row.get("kind", "?"))
        obstacles.append(
            ObstacleSpec(
                kind=kind,
                name=str(row.get("name", f"{kind} {i + 1}")),
                x=float(row.get("x_m", math.nan)),
                y=float(row.get("y_m", math.nan)),
                z=float(row.get("z_m", 0.0)),
                radius=float(row.get("radius_m", math.nan)),
                height=float(row.get("height_m", math.inf)),
                velocity=tuple(float(v) for v in row.get("velocity_mps", (0.0, 0.0, 0.0))),
            )
        )
        obstacles[-1] = _with_pieces(obstacles[-1], row, i)
    return ScenarioInfo(
        name=str(scen.get("name", path.parent.name)),
        dt=float(scen.get("dt_s", 0.5)),
        uav_names=tuple(str(u.get("name", f"UAV{i + 1}")) for i, u in enumerate(uavs)),
        obstacles=tuple(obstacles),
        limits=_limits(model),
        change_times=tuple(starts[1:]),
        model=model,
        horizon_long=int(mpc["horizon_long"]),
        horizon_short=int(mpc["horizon_short"]),
        protection_radius=float(mpc["protection_radius"]),
        workspace=_workspace_bounds(raw.get("workspace", {})),
    )


def load_result(directory: str | Path) -> Result:
    """Load ``trajectory.csv``, ``leader.csv``, ``scenario.toml`` (and ``summary.json``).

    Parameters
    ----------
    directory
        A result directory.

    Returns
    -------
    Result
        UAV tracks in slot order (the scenario's ``[[uavs]]`` order, then any other UAV in
        file order), the leader track and the scenario data.

    Raises
    ------
    ConfigurationError
        A file is missing, lacks a column or holds a non-numeric value.
    """
    directory = Path(directory)
    scenario = _scenario_info(directory / "scenario.toml")
    traj_path = directory / "trajectory.csv"
    model = scenario.model
    required = (*COMMON_COLUMNS, *model.state_names, *model.control_names)
    uavs = _tracks(traj_path, read_columns(traj_path, tuple(dict.fromkeys(required))), "uav")
    uavs = {n: _with_kinematics(tr, model) for n, tr in uavs.items()}
    if not uavs:
        raise ConfigurationError("no rows", source=str(traj_path))
    lead_path = directory / "leader.csv"
    leader = _tracks(lead_path, read_columns(lead_path, LEADER_COLUMNS), None)
    if not leader:
        raise ConfigurationError("no rows", source=str(lead_path))
    order = [n for n in scenario.uav_names if n in uavs] + [n for n in uavs]
    summary = read_summary(directory) or {}
    return Result(
        directory=directory,
        scenario=scenario,
        uavs=tuple(uavs[n] for n in dict.fromkeys(order)),
        leader=leader["leader"],
        summary=summary,
    )


# --------------------------------------------------------------------------- computations


def finite_difference(t: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward differences ``(X(k+1) - X(k)) / (t(k+1) - t(k))``, placed at ``t(k)``.

    Parameters
    ----------
    t, values
        Sample times (s) and values, same length K + 1.

    Returns
    -------
    tuple of ndarray
        ``t[:-1]`` and the K rates.
    """
    t = np.asarray(t, dtype=float)
    values = np.asarray(values, dtype=float)
    return t[:-1], np.diff(values) / np.diff(t)


def along_track_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Cumulative horizontal path length (m), starting at 0."""
    steps = np.hypot(np.diff(x), np.diff(y))
    return np.concatenate(([0.0], np.cumsum(steps)))


def closest_approach(
    s: np.ndarray, x: np.ndarray, y: np.ndarray, obstacle: ObstacleSpec, step: float = 1.0
) -> tuple[float, float]:
    """Closest horizontal approach of a path to an obstacle's centre.

    Parameters
    ----------
    s, x, y
        Along-track distance (:func:`along_track_distance`) and positions of the path (m).
    obstacle
        The obstacle (its ``x``, ``y``).
    step
        The path is resampled every ``step`` metres of ``s``.

    Returns
    -------
    tuple of float
        Along-track distance of the closest point and its horizontal distance to the centre.
    """
    fine = np.linspace(0.0, s[-1], min(20001, int(s[-1] / step) + 2))
    d = np.hypot(np.interp(fine, s, x) - obstacle.x, np.interp(fine, s, y) - obstacle.y)
    k = int(np.argmin(d))
    return float(fine[k]), float(d[k])


def _silhouette(obstacle: ObstacleSpec, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper altitude of an obstacle's side view at offsets u (m) from its centre."""
    half = np.sqrt(np.maximum(obstacle.radius**2 - u**2, 0.0))
    if obstacle.kind == "hemisphere":
        return np.full_like(u, obstacle.z), obstacle.z + half
    if obstacle.kind == "sphere":
        return obstacle.z - half, obstacle.z + half
    return np.zeros_like(u), np.full_like(u, obstacle.height)


def _top(obstacle: ObstacleSpec) -> float:
    """Highest point of an obstacle (m); ``inf`` for an unbounded one."""
    if obstacle.kind in ("hemisphere", "sphere"):
        return obstacle.z + obstacle.radius
    return obstacle.height


def _swarm_spread(result: Result) -> float:
    """Largest horizontal distance of any UAV from the leader at the same sample (m)."""
    lead = result.leader
    spread = 0.0
    for track in result.uavs:
        n = min(len(track.t), len(lead.t))
        d = np.hypot(track["x"][:n] - lead["x"][:n], track["y"][:n] - lead["y"][:n])
        spread = max(spread, float(np.nanmax(d, initial=0.0)))
    return spread


# --------------------------------------------------------------------------- drawing helpers


def _mpl() -> Any:
    """matplotlib, imported lazily with the Agg backend."""
    mpl = require("matplotlib")
    mpl.use("Agg")
    return mpl


def _figure(figsize: tuple[float, float]) -> Any:
    _mpl()
    from matplotlib.figure import Figure  # deferred: matplotlib (heavy)

    return Figure(figsize=figsize, dpi=110, layout="constrained")


def uav_colour(index: int) -> str:
    """Colour of the UAV in slot ``index`` (0-based), consistent across all figures."""
    palette = UAV_COLOURS + _EXTRA_COLOURS
    return palette[index % len(palette)]


def _title(fig: Any, result: Result, caption: str) -> None:
    solver = f", {result.solver}" if result.solver else ""
    fig.suptitle(f"{caption}  ({result.scenario.name}{solver})", fontsize=11)


def _obstacle_style(obstacle: ObstacleSpec) -> tuple[str, dict[str, Any]]:
    """Legend label and patch style of an obstacle, by kind (and finite height)."""
    if obstacle.kind == "cylinder" and math.isfinite(obstacle.height):
        return "finite cylinder (jungle / mountain)", {
            "facecolor": "yellowgreen",
            "edgecolor": "darkolivegreen",
            "hatch": "//",
        }
    if obstacle.kind == "cylinder":
        return "infinite cylinder (thunderstorm)", {
            "facecolor": "lightsteelblue",
            "edgecolor": "darkslategray",
            "hatch": "xx",
        }
    if obstacle.kind == "hemisphere":
        return "hemisphere (air defence)", {"facecolor": "orange", "edgecolor": "darkorange"}
    if obstacle.kind == "sphere":
        return "sphere (early warning)", {"facecolor": "khaki", "edgecolor": "goldenrod"}
    if obstacle.kind == "box":
        return "box (building)", {"facecolor": "rosybrown", "edgecolor": "saddlebrown"}
    if obstacle.kind == "wall":
        return "wall (openings: gaps)", {"facecolor": "slategray", "edgecolor": "black"}
    return f"{obstacle.kind}", {"facecolor": "lightgrey", "edgecolor": "dimgrey"}


def _drawable(result: Result) -> list[ObstacleSpec]:
    return [
        o
        for o in result.scenario.obstacles
        if math.isfinite(o.x) and math.isfinite(o.y) and math.isfinite(o.radius)
    ]


def _obstacle_legend(obstacles: Sequence[ObstacleSpec]) -> list[Any]:
    """Proxy patches, one per obstacle class present (for the legend)."""
    from matplotlib.patches import Patch  # deferred: matplotlib (heavy)

    styles = dict(_obstacle_style(o) for o in obstacles)
    return [Patch(label=k, alpha=0.5, **v) for k, v in styles.items()]


def _label(ax: Any, x: float, y: float, text: str, **kwargs: Any) -> None:
    ax.text(
        x,
        y,
        text,
        fontsize=8,
        ha="center",
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
        **kwargs,
    )


def save_figure(fig: Any, stem: Path, formats: Sequence[str]) -> list[Path]:
    """Write ``fig`` as ``stem.<fmt>`` for every format; returns the paths written."""
    paths = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, format=fmt)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- Figs. 9-11


def _snapshot_indices(t: np.ndarray) -> list[int]:
    """Samples at t = 0, 6, 12, ... s and the last sample."""
    marks = np.arange(0.0, t[-1] + 1e-9, SNAPSHOT_PERIOD)
    idx = [int(np.argmin(np.abs(t - m))) for m in marks] + [len(t) - 1]
    return list(dict.fromkeys(idx))


def _finite(values: Sequence[float]) -> list[float]:
    return [v for v in values if math.isfinite(v)]


def _draw_workspace_top(ax: Any, result: Result) -> None:
    """The horizontal workspace bounds on the top view: a box when all four sides are finite,
    else a line per finite side."""
    from matplotlib.patches import Rectangle  # deferred: matplotlib (heavy)

    x0, x1, y0, y1 = result.scenario.workspace[:4]
    if not _finite((x0, x1, y0, y1)):
        return
    label = "workspace bounds"
    if len(_finite((x0, x1, y0, y1))) == 4:
        ax.add_patch(
            Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, label=label, **WORKSPACE_STYLE)
        )
        return
    for v in _finite((x0, x1)):
        ax.axvline(v, label=label, **WORKSPACE_STYLE)
        label = "_nolegend_"
    for v in _finite((y0, y1)):
        ax.axhline(v, label=label, **WORKSPACE_STYLE)
        label = "_nolegend_"


def _workspace_z_range(result: Result, lo: float, hi: float) -> tuple[float, float]:
    """The altitude range ``(lo, hi)`` (m) of a figure widened to show the ground and ceiling."""
    z_min, z_max = result.scenario.workspace[4:]
    if math.isfinite(z_min):
        lo = min(lo, z_min - 5.0)
    if math.isfinite(z_max):
        hi = max(hi, z_max + 5.0)
    return lo, hi


def _draw_workspace_section(ax: Any, result: Result, lo: float, hi: float) -> None:
    """The ground and the ceiling on an altitude axis shown over [lo, hi] (m): solid lines,
    the space beyond them shaded, and dotted lines at R^p inside them."""
    z_min, z_max = result.scenario.workspace[4:]
    rp = result.scenario.protection_radius
    margin = "R^p from the ground / ceiling"
    for z, beyond, inner, name in (
        (z_min, lo, z_min + rp, "ground"),
        (z_max, hi, z_max - rp, "ceiling"),
    ):
        if not math.isfinite(z):
            continue
        key = "z_min_m" if name == "ground" else "z_max_m"
        ax.axhline(z, label=f"{name} (workspace.{key})", **WORKSPACE_STYLE)
        ax.axhspan(min(beyond, z), max(beyond, z), color=WORKSPACE_STYLE["color"], alpha=0.15, lw=0)
        ax.axhline(inner, color=WORKSPACE_STYLE["color"], ls=":", lw=1.0, label=margin)
        margin = "_nolegend_"


def _draw_workspace_3d(ax: Any, result: Result) -> None:
    """The ground and the ceiling as translucent planes over the x-y extent of a 3-D axes
    (those inside its altitude range)."""
    z_lo, z_hi = ax.get_zlim()
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    xs, ys = np.meshgrid([x0, x1], [y0, y1])
    for z in _finite(result.scenario.workspace[4:]):
        if z_lo <= z <= z_hi:
            ax.plot_surface(xs, ys, np.full_like(xs, z), color=WORKSPACE_STYLE["color"], alpha=0.12)
    ax.set_xlim(x0, x1)  # the planes span the axes exactly: keep their limits
    ax.set_ylim(y0, y1)
    ax.set_zlim(z_lo, z_hi)


def _add_footprint(ax: Any, o: ObstacleSpec, alpha: float) -> None:
    """An obstacle's footprint on the top view: its circle, or its pieces as turned
    rectangles. A wall's pieces that do not span its full height (the sills and lintels of
    its openings) are drawn faint with dashed edges: the openings show as gaps in the wall."""
    from matplotlib.patches import Circle, Polygon  # deferred: matplotlib (heavy)

    style = _obstacle_style(o)[1]
    if not o.pieces:
        ax.add_patch(Circle((o.x, o.y), o.radius, alpha=alpha, **style))
        return
    for piece in o.pieces:
        full = piece[5] <= o.z and piece[6] >= o.height
        kw = dict(style) if full else {**style, "linestyle": "--", "fill": False}
        ax.add_patch(Polygon(_piece_corners(piece), closed=True, alpha=alpha, **kw))


def plot_top_view(result: Result) -> Any:
    """Fig. 9: x-y trajectories, obstacles to scale, formation snapshots every 6 s."""
    fig = _figure((9.0, 7.0))
    ax = fig.add_subplot()
    obstacles = _drawable(result)
    n = min(len(tr.t) for tr in result.uavs)
    snaps = list(_snapshot_indices(result.uavs[0].t[:n]))
    for o in obstacles:
        _add_footprint(ax, o, 0.5)
        _label(ax, o.x, o.y, o.name + (" (t = 0)" if o.moving else ""), va="center")
        if o.moving:  # where it is at every formation snapshot
            for k in snaps[1:]:
                t = float(result.uavs[0].t[k])
                m = o.at(t)
                _add_footprint(ax, m, 0.15)
                _label(ax, m.x, m.y, f"{t:g} s", va="center")
    lead = result.leader
    ax.plot(lead["x"], lead["y"], label="virtual leader", **LEADER_STYLE)
    for i, track in enumerate(result.uavs):
        ax.plot(track["x"], track["y"], color=uav_colour(i), lw=1.4, label=track.name)
        ax.plot(track["x"][0], track["y"][0], "o", color=uav_colour(i), ms=4)
    for k in snaps:
        xs = [tr["x"][k] for tr in result.uavs]
        ys = [tr["y"][k] for tr in result.uavs]
        ax.plot(xs + xs[:1], ys + ys[:1], "k--", lw=0.8)
        ax.scatter(xs, ys, c=[uav_colour(i) for i in range(len(xs))], s=14, zorder=3)
        _label(ax, max(xs), max(ys), f"{result.uavs[0].t[k]:g} s", va="bottom")
    _draw_workspace_top(ax, result)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + _obstacle_legend(obstacles), fontsize=8, loc="best")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    _title(fig, result, f"Top view; formation (dashed) every {SNAPSHOT_PERIOD:g} s")
    return fig


def _draw_pieces_section(
    ax: Any,
    o: ObstacleSpec,
    s_lead: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    s_star: float,
    top: float,
) -> float:
    """A box's or wall's pieces on the section view: each piece's extent along the leader's
    track direction at ``s_star`` (m) and its altitudes; pieces the leader's path passes over
    (a window's sill and lintel) opaque, the others faint. Returns the highest altitude."""
    from matplotlib.patches import Rectangle  # deferred: matplotlib (heavy)

    def at(s: np.ndarray | float) -> np.ndarray:
        return np.stack([np.interp(s, s_lead, x), np.interp(s, s_lead, y)], axis=-1)

    p = at(s_star)
    tangent = at(s_star + 1.0) - at(s_star - 1.0)
    tangent = tangent / max(float(np.linalg.norm(tangent)), 1e-12)
    path = at(np.linspace(s_star - o.radius, s_star + o.radius, 4001))
    style = _obstacle_style(o)[1]
    peak = -math.inf
    for piece in o.pieces:
        u = (_piece_corners(piece) - p) @ tangent
        ex = np.array([math.cos(piece[4]), -math.sin(piece[4])])
        ey = np.array([math.sin(piece[4]), math.cos(piece[4])])
        d = path - np.array(piece[:2])
        over = np.any((np.abs(d @ ex) <= piece[2]) & (np.abs(d @ ey) <= piece[3]))
        z0, z1 = piece[5], min(piece[6], top)
        rect = Rectangle((s_star + u.min(), z0), float(np.ptp(u)), z1 - z0, lw=1, **style)
        rect.set_alpha(0.45 if over else 0.12)
        ax.add_patch(rect)
        peak = max(peak, piece[6])
    return float(peak)


def plot_section_view(result: Result) -> Any:
    """Fig. 10: altitude against along-track distance, obstacles along the swarm's corridor.

    Every obstacle whose footprint comes within the swarm's spread (largest UAV distance from
    the leader) of the leader's path is drawn full size, in side view, centred on the leader's
    along-track distance at its closest approach.
    """
    fig = _figure((11.0, 5.0))
    ax = fig.add_subplot()
    lead = result.leader
    s_lead = along_track_distance(lead["x"], lead["y"])
    ax.plot(s_lead, lead["z"], label="virtual leader", **LEADER_STYLE)
    for i, track in enumerate(result.uavs):
        s = along_track_distance(track["x"], track["y"])
        ax.plot(s, track["z"], color=uav_colour(i), lw=1.3, label=track.name)
    spread = _swarm_spread(result)
    shown = []
    for o in _drawable(result):
        s_star, d_min = closest_approach(s_lead, lead["x"], lead["y"], o)
        if d_min < o.radius + spread:
            shown.append((o, s_star))
    zs = [np.nanmax(tr["z"]) for tr in (*result.uavs, lead)]
    tops = [_top(o) for o, _ in shown if math.isfinite(_top(o))]
    top = 1.15 * float(max([*zs, *tops])) + 5.0
    for o, s_star in shown:
        if o.pieces:
            peak = _draw_pieces_section(ax, o, s_lead, lead["x"], lead["y"], s_star, top)
            _label(ax, s_star, peak if peak < top else 0.9 * top, o.name, va="bottom")
            continue
        u = np.linspace(-o.radius, o.radius, 101)
        low, up = _silhouette(o, u)
        ax.fill_between(
            s_star + u, low, np.minimum(up, top), alpha=0.45, lw=1, **_obstacle_style(o)[1]
        )
        peak = float(np.max(up))
        _label(ax, s_star, peak if peak < top else 0.9 * top, o.name, va="bottom")
    zmin = min(float(np.nanmin(tr["z"])) for tr in (*result.uavs, lead))
    z_lo, z_hi = _workspace_z_range(result, min(0.0, zmin - 5.0), top)
    _draw_workspace_section(ax, result, z_lo, z_hi)
    handles, _ = ax.get_legend_handles_labels()
    legend = handles + _obstacle_legend([o for o, _ in shown])
    fig.legend(handles=legend, fontsize=8, loc="outside right upper")
    ax.set_ylim(z_lo, z_hi)
    ax.set_xlabel("along-track distance (m)  (UAVs: their own; obstacles: the leader's)")
    ax.set_ylabel("altitude z (m)")
    ax.grid(alpha=0.3)
    _title(fig, result, "Section view")
    return fig


def _surface(ax: Any, o: ObstacleSpec, ztop: float) -> float:
    """Draw an obstacle's surface on a 3-D axes; returns the height of its label."""
    return surface_artist(ax, o, ztop)[1]


def _pieces_artist(ax: Any, o: ObstacleSpec, ztop: float) -> tuple[Any, float]:
    """A box's or wall's pieces as prisms (clipped at ``ztop``), one collection: (the
    artist, its label height)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # deferred: matplotlib (heavy)

    faces = []
    for piece in o.pieces:
        c = _piece_corners(piece)
        z0, z1 = piece[5], min(piece[6], ztop)
        bottom = [(px, py, z0) for px, py in c]
        roof = [(px, py, z1) for px, py in c]
        faces += [bottom, roof]
        faces += [[bottom[j], bottom[j - 1], roof[j - 1], roof[j]] for j in range(4)]
    style = _obstacle_style(o)[1]
    art = Poly3DCollection(
        faces, facecolor=style["facecolor"], alpha=0.35, lw=0.3, edgecolor="grey"
    )
    ax.add_collection3d(art)
    pts = np.array([v for face in faces for v in face])
    ax.auto_scale_xyz(pts[:, 0], pts[:, 1], pts[:, 2], had_data=True)  # collections do not
    return art, min(o.height, ztop)


def surface_artist(ax: Any, o: ObstacleSpec, ztop: float) -> tuple[Any, float]:
    """Draw an obstacle's surface on a 3-D axes: (the surface artist, its label height)."""
    if o.pieces:
        return _pieces_artist(ax, o, ztop)
    theta = np.linspace(0.0, 2.0 * np.pi, 36)
    if o.kind in ("hemisphere", "sphere"):
        lo = 0.0 if o.kind == "hemisphere" else -np.pi / 2
        phi = np.linspace(lo, np.pi / 2, 12)
        th, ph = np.meshgrid(theta, phi)
        xs = o.x + o.radius * np.cos(ph) * np.cos(th)
        ys = o.y + o.radius * np.cos(ph) * np.sin(th)
        zs = o.z + o.radius * np.sin(ph)
        label_z = o.z + o.radius
    else:
        label_z = min(o.height, ztop)
        th, zs = np.meshgrid(theta, np.array([0.0, label_z]))
        xs = o.x + o.radius * np.cos(th)
        ys = o.y + o.radius * np.sin(th)
    style = _obstacle_style(o)[1]
    art = ax.plot_surface(
        xs, ys, zs, color=style["facecolor"], alpha=0.35, lw=0.3, edgecolor="grey"
    )
    return art, label_z


def plot_view_3d(result: Result) -> Any:
    """Fig. 11: 3-D trajectories and obstacles (tall ones clipped above the flight)."""
    fig = _figure((9.0, 7.0))
    ax = fig.add_subplot(projection="3d")
    lead = result.leader
    ax.plot(lead["x"], lead["y"], lead["z"], label="virtual leader", **LEADER_STYLE)
    for i, track in enumerate(result.uavs):
        ax.plot(track["x"], track["y"], track["z"], color=uav_colour(i), label=track.name)
    zs = [float(np.nanmax(tr["z"])) for tr in (*result.uavs, lead)]
    obstacles = _drawable(result)
    tops = [_top(o) for o in obstacles if math.isfinite(_top(o))]
    ztop = max([max(zs) + CLIP_MARGIN, *tops])
    for o in obstacles:
        ax.text(o.x, o.y, _surface(ax, o, ztop), o.name, fontsize=8, ha="center")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + _obstacle_legend(obstacles), fontsize=8, loc="upper left")
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    zmin = min([0.0, *(float(np.nanmin(tr["z"])) for tr in (*result.uavs, lead))])
    zmin = _workspace_z_range(result, zmin, ztop)[0]
    ax.set_zlim(zmin, ztop)
    ax.set_box_aspect((x1 - x0, y1 - y0, max(ztop - zmin, 0.3 * max(x1 - x0, y1 - y0))))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    _draw_workspace_3d(ax, result)
    _title(fig, result, f"3-D view (unbounded obstacles clipped at {ztop:.0f} m)")
    return fig


# --------------------------------------------------------------------------- Figs. 12-20

Series = Callable[[Track], tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass(frozen=True)
class _Panel:
    """One time-series panel: y label, per-UAV series, dashed reference lines."""

    ylabel: str
    series: Series
    refs: tuple[tuple[float, str], ...] = ()
    log: bool = False
    step: bool = False
    offset: float = 0.0
    changes: bool = False


def _time_figure(result: Result, caption: str, panels: Sequence[_Panel]) -> Any:
    """Panels stacked over a shared time axis, one line per UAV, one legend for the figure."""
    fig = _figure((9.0, 2.6 * len(panels) + 0.8))
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    n = len(result.uavs)
    for ax, panel in zip(axes, panels, strict=True):
        for i, track in enumerate(result.uavs):
            t, y = panel.series(track)
            y = y + panel.offset * (i - (n - 1) / 2)
            style = {"color": uav_colour(i), "lw": 1.2, "label": track.name}
            if panel.step:
                style["drawstyle"] = "steps-post"
            ax.plot(t, y, **style)
        for value, text in panel.refs:
            ax.axhline(value, color="black", ls="--", lw=0.9, label=text)
        if panel.changes:
            for tc in result.scenario.change_times:
                ax.axvline(tc, color="dimgrey", ls=":", lw=1.2, label="formation change")
        if panel.log:
            ax.set_yscale("log", nonpositive="mask")
        ax.set_ylabel(panel.ylabel)
        ax.grid(alpha=0.3)
        handles, labels = ax.get_legend_handles_labels()
        extra = {lb: h for h, lb in zip(handles, labels, strict=True) if lb not in _names(result)}
        if extra:
            ax.legend(extra.values(), extra.keys(), fontsize=7, loc="best")
    axes[-1].set_xlabel("time t (s)")
    lines = [axes[0].get_lines()[i] for i in range(n)]
    fig.legend(lines, _names(result), loc="outside right center", fontsize=8)
    _title(fig, result, caption)
    return fig


def _names(result: Result) -> list[str]:
    return [tr.name for tr in result.uavs]


def _column(name: str, scale: float = 1.0) -> Series:
    return lambda tr: (tr.t, scale * tr[name])


def _rate(name: str) -> Series:
    return lambda tr: finite_difference(tr.t, tr[name])


def _yaw_deg(track: Track) -> np.ndarray:
    """Yaw in degrees, unwrapped (the file already holds it unwrapped; this is idempotent)."""
    return np.degrees(np.unwrap(track["psi"]))


def _bounds(lo: float, hi: float, what: str) -> tuple[tuple[float, str], ...]:
    """Dashed bound lines; none where the model has no such bound (NaN)."""
    return tuple((v, f"{what} bounds") for v in (lo, hi) if math.isfinite(v))


def plot_states(result: Result) -> Any:
    """Figs. 12-14: horizontal speed, yaw (deg, unwrapped) and vertical speed against time."""
    lim = result.scenario.limits
    return _time_figure(
        result,
        "States (the model's bounds dashed: Table 5 for eq. 3)",
        [
            _Panel("horizontal speed v (m/s)", _column("v"), _bounds(lim.v_min, lim.v_max, "v")),
            _Panel("yaw angle ψ (deg)", lambda tr: (tr.t, _yaw_deg(tr))),
            _Panel(
                "vertical speed λ (m/s)",
                _column("lambda"),
                _bounds(lim.lambda_min, lim.lambda_max, "λ"),
            ),
        ],
    )


def plot_rates(result: Result) -> Any:
    """Figs. 15-17: forward-difference rates of v, psi (deg/s) and lambda, with limits."""
    lim = result.scenario.limits
    dpsi = math.degrees(lim.dpsi_max)
    return _time_figure(
        result,
        "Rates (X(k+1) - X(k)) / dt (limits dashed)",
        [
            _Panel("dv/dt (m/s²)", _rate("v"), _bounds(-lim.dv_max, lim.dv_max, "dv/dt")),
            _Panel(
                "dψ/dt (deg/s)",
                lambda tr: finite_difference(tr.t, _yaw_deg(tr)),
                _bounds(-dpsi, dpsi, "dψ/dt"),
            ),
            _Panel(
                "dλ/dt (m/s²)", _rate("lambda"), _bounds(-lim.dlambda_max, lim.dlambda_max, "dλ/dt")
            ),
        ],
    )


def plot_horizon(result: Result) -> Any:
    """Fig. 18: prediction horizon N_p against time (lines offset so overlaps show)."""
    sc = result.scenario
    fig = _time_figure(
        result,
        "Prediction horizon (UAV lines offset by 0.05 for visibility)",
        [_Panel("prediction horizon N_p", _column("horizon"), step=True, offset=0.05)],
    )
    ax = fig.axes[0]
    values = [v for tr in result.uavs for v in tr["horizon"][np.isfinite(tr["horizon"])]]
    lo = int(min([sc.horizon_short, *values]))
    hi = int(max([sc.horizon_long, *values]))
    ax.set_yticks(range(lo, hi + 1))
    ax.set_ylim(lo - 0.5, hi + 0.5)
    return fig


def plot_errors(result: Result) -> Any:
    """Fig. 19: horizontal and vertical position error against time, formation changes."""

    def horizontal(tr: Track) -> tuple[np.ndarray, np.ndarray]:
        return tr.t, np.hypot(tr["x"] - tr["x_ref"], tr["y"] - tr["y_ref"])

    return _time_figure(
        result,
        "Position error with respect to the formation slot",
        [
            _Panel(
                "horizontal error (m)",
                horizontal,
                ((FORMED_THRESHOLD, f"{FORMED_THRESHOLD:g} m formed threshold"),),
                changes=True,
            ),
            _Panel(
                "vertical error z - z_ref (m)",
                lambda tr: (tr.t, tr["z"] - tr["z_ref"]),
                changes=True,
            ),
        ],
    )


def plot_solve_time(result: Result) -> Any:
    """Fig. 20: solve time per UAV per step (ms), log scale, sample period as reference."""
    period = 1000.0 * result.scenario.dt
    return _time_figure(
        result,
        "Solve time per step",
        [
            _Panel(
                "solve time (ms)",
                _column("solve_time_s", 1000.0),
                ((period, f"sample period {period:g} ms"),),
                log=True,
            )
        ],
    )


#: figure name (output file stem) -> drawing function
FIGURES: dict[str, Callable[[Result], Any]] = {
    "top_view": plot_top_view,
    "section_view": plot_section_view,
    "view_3d": plot_view_3d,
    "states": plot_states,
    "rates": plot_rates,
    "horizon": plot_horizon,
    "errors": plot_errors,
    "solve_time": plot_solve_time,
}


def draw_figures(directory: str | Path, formats: Sequence[str] = ("png",)) -> list[Path]:
    """Draw every figure of :data:`FIGURES` from a result directory into ``directory/figures``.

    Parameters
    ----------
    directory
        Result directory holding ``trajectory.csv``, ``leader.csv`` and ``scenario.toml``.
    formats
        File formats, among ``png``, ``svg`` and ``pdf``.

    Returns
    -------
    list of Path
        The files written, figure by figure, format by format.
    """
    fmts = [f.lower().lstrip(".") for f in formats]
    bad = [f for f in fmts if f not in FORMATS]
    if bad:
        raise ConfigurationError(
            f"unknown figure format {bad[0]!r} (allowed: {', '.join(FORMATS)})"
        )
    result = load_result(directory)
    out = Path(directory) / "figures"
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for stem, draw in FIGURES.items():
        paths += save_figure(draw(result), out / stem, fmts)
    return paths

"""3-D animation of a result directory (``swarmpc animate DIR``): GIF, or MP4 with ffmpeg.

Every drawn frame shows, at one sample k:

* each UAV's position (dot) and a short trail (its last :data:`TRAIL_SECONDS` seconds);
* the virtual leader (grey cross) and its trail (dashed, :data:`~swarmpc.framework.analysis.figures.
  LEADER_STYLE`);
* the formation links: a closed dashed polygon through the UAVs in slot order (UAV1 -> UAV2
  -> ... -> UAVn -> UAV1), the same convention as the formation snapshots of the top view
  (Fig. 9); with a slot order that follows the shape (as in the paper's hexagon and triangle)
  it is the formation's outline;
* each UAV's predicted horizon (dotted, with small markers): see :func:`predicted_horizons`;
* the obstacles, to scale, drawn once with the surfaces of the 3-D figure (Fig. 11), tall ones
  clipped above the flight; the moving artists are always painted over them;
* the title ``t = ... s``.

The solver's plan is not stored in ``trajectory.csv``. The horizon drawn is a reconstruction:
**the applied command held over the horizon**, i.e. the recorded command U(k) = (v_cmd,
psi_cmd, z_cmd) rolled forward N_p(k) steps (the ``horizon`` column) through the scenario's
motion model (eq. 3 for the semi-decoupled model). It equals the prediction of eq. 9 only for
a control horizon N_m = 1; with N_m > 1 (Table 8: 3) the solver's own plan changes the
command at steps 1 .. N_m - 1, which this picture does not show.

Only the files of the directory are read: :func:`~swarmpc.framework.analysis.figures.load_result`
for the tracks and obstacle geometry, :func:`~swarmpc.framework.analysis.results.read_scenario` of
``scenario.toml`` for the motion model and the sample period. matplotlib runs with the Agg
backend; a GIF is written by Pillow (shipped with matplotlib), an MP4 by ffmpeg.
"""

from __future__ import annotations

import io
import logging
import math
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmpc.framework.analysis.figures import (
    CLIP_MARGIN,
    LEADER_STYLE,
    Result,
    _drawable,
    _figure,
    _surface,
    _title,
    _top,
    load_result,
    surface_artist,
    uav_colour,
)
from swarmpc.framework.analysis.results import read_scenario, result_directory
from swarmpc.framework.core.errors import ConfigurationError

__all__ = [
    "DPI",
    "FIGSIZE",
    "FORMATS",
    "FPS_RANGE",
    "TRAIL_SECONDS",
    "animate",
    "frame_indices",
    "predicted_horizons",
    "resolve_format",
    "state_matrix",
]

log = logging.getLogger(__name__)

#: accepted values of ``--format``
FORMATS = ("auto", "gif", "mp4")
#: allowed frames per second, inclusive
FPS_RANGE = (1, 60)
#: figure size (inches) and resolution (dots per inch) of a frame: 512 x 384 pixels
FIGSIZE = (6.4, 4.8)
DPI = 80
#: length of the trails behind the UAVs and the leader (s)
TRAIL_SECONDS = 5.0
#: zoom of the 3-D box inside its axes (matplotlib's default 1 leaves wide margins)
ZOOM = 1.15
#: z-order of the moving artists: above every obstacle surface. matplotlib's 3-D axes sorts
#: surfaces by depth (z-orders above the axes') but not lines, which keep z-order 2 and would
#: be painted under every surface, in front of it or not; the flight is drawn over the
#: translucent obstacles instead.
FLIGHT_ZORDER = 1000
_SUFFIX = {"gif": ".gif", "mp4": ".mp4"}


# --------------------------------------------------------------------------- options


def _check_options(fps: int, every: int) -> None:
    """Refuse ``--fps`` outside :data:`FPS_RANGE` and ``--every`` below 1."""
    lo, hi = FPS_RANGE
    if isinstance(fps, bool) or not isinstance(fps, int) or not lo <= fps <= hi:
        raise ConfigurationError(f"must be an integer in {lo}..{hi}, got {fps!r}", "--fps")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ConfigurationError(f"must be an integer >= 1, got {every!r}", "--every")


def resolve_format(fmt: str, out: str | os.PathLike[str] | None = None) -> str:
    """The container to write: ``"gif"`` or ``"mp4"``.

    Parameters
    ----------
    fmt
        ``"gif"``, ``"mp4"`` or ``"auto"``. ``auto`` takes the suffix of ``out`` when it is
        ``.gif`` or ``.mp4``, otherwise MP4 when ``ffmpeg`` is on the PATH, else GIF.
    out
        The requested output file, if any.

    Raises
    ------
    ConfigurationError
        Unknown format, MP4 without ffmpeg, or an ``out`` suffix contradicting ``fmt``.
    """
    if fmt not in FORMATS:
        raise ConfigurationError(f"must be one of {', '.join(FORMATS)}, got {fmt!r}", "--format")
    suffix = Path(out).suffix.lower() if out is not None else ""
    have_ffmpeg = shutil.which("ffmpeg") is not None
    chosen = fmt
    if fmt == "auto":
        by_suffix = {v: k for k, v in _SUFFIX.items()}.get(suffix)
        chosen = by_suffix or ("mp4" if have_ffmpeg else "gif")
    if chosen == "mp4" and not have_ffmpeg:
        raise ConfigurationError(
            "mp4 needs ffmpeg on the PATH, which was not found (allowed without it: gif, auto)",
            "--format",
        )
    if suffix in _SUFFIX.values() and suffix != _SUFFIX[chosen]:
        raise ConfigurationError(
            f"suffix {suffix} does not match the format {chosen} (use {_SUFFIX[chosen]})", "--out"
        )
    return chosen


def frame_indices(n_samples: int, every: int) -> np.ndarray:
    """Samples drawn: 0, every, 2 every, ... below ``n_samples`` (``ceil(n / every)`` frames)."""
    return np.arange(0, n_samples, every)


# --------------------------------------------------------------------------- horizons


def state_matrix(result: Result, model: Any, columns: Sequence[str]) -> np.ndarray:
    """Columns of every UAV track in the order ``columns``, shape (n_uav, T, len(columns)).

    ``columns`` are names of ``trajectory.csv`` (e.g. the model's ``state_names`` or
    ``control_names``); T is the shortest track's length.

    Raises
    ------
    ConfigurationError
        A name of the model is not a column of ``trajectory.csv``.
    """
    absent = [c for c in columns if c not in result.uavs[0].columns]
    if absent:
        raise ConfigurationError(
            f"the motion model {getattr(model, 'name', '?')!r} needs columns "
            f"{', '.join(absent)}, which trajectory.csv lacks",
            source=str(result.directory / "trajectory.csv"),
        )
    n = min(len(tr.t) for tr in result.uavs)
    return np.stack([np.stack([tr[c][:n] for c in columns], axis=-1) for tr in result.uavs])


def predicted_horizons(result: Result, model: Any, dt: float) -> np.ndarray:
    """Predicted positions of every UAV at every sample: the applied command held.

    For UAV i at sample k, X(k) from ``trajectory.csv`` is rolled forward N_p(k) steps (the
    ``horizon`` column) with the command U(k) = (v_cmd, psi_cmd, z_cmd) held, through
    ``model.step_batch`` (eq. 3 for the semi-decoupled model):
    X(k + s + 1 | k) = f(X(k + s | k), U(k)). This is *not* the solver's full plan (see the
    module docstring).

    Parameters
    ----------
    result
        A loaded result directory.
    model
        The scenario's motion model (a :class:`~swarmpc.framework.core.protocols.MotionModel`).
    dt
        Sample period tau (s).

    Returns
    -------
    ndarray
        Shape (n_uav, T, H + 1, 3): x, y, z (m) of predicted step s = 0 .. H, with
        H = max N_p over the run. Step 0 is the recorded position X(k); steps s >= 1 are NaN
        beyond N_p(k) and at samples without a command (the last).
    """
    X = state_matrix(result, model, model.state_names)
    U = state_matrix(result, model, model.control_names)
    n_p = state_matrix(result, model, ("horizon",))[..., 0]
    finite = n_p[np.isfinite(n_p)]
    h_max = int(finite.max()) if finite.size else 0
    pos = list(model.position_indices)
    out = np.full((*X.shape[:2], h_max + 1, 3), np.nan)
    out[:, :, 0] = X[..., pos]
    for s in range(1, h_max + 1):
        X = model.step_batch(X, U, dt)
        out[:, :, s] = np.where((s <= n_p)[..., None], X[..., pos], np.nan)
    return out


# --------------------------------------------------------------------------- drawing


class _Scene:
    """The artists of the animation and their update for sample k."""

    def __init__(self, result: Result, horizons: np.ndarray, dt: float) -> None:
        self.result = result
        self.horizons = horizons
        self.trail = max(1, round(TRAIL_SECONDS / dt))
        self.uav_xyz = horizons[:, :, 0, :]  # (n_uav, T, 3): the recorded positions
        n = self.uav_xyz.shape[1]
        lead = result.leader
        self.lead_xyz = np.stack([lead[c][:n] for c in ("x", "y", "z")], axis=-1)
        self.fig = _figure(FIGSIZE)
        self.ax = self.fig.add_subplot(projection="3d")
        self._static()
        self._artists()
        # lay out once (constrained layout), then freeze it: nothing moves but the flight
        self.update(0)
        self.fig.draw_without_rendering()
        self.fig.set_layout_engine("none")

    def _static(self) -> None:
        """Obstacles (surfaces of Fig. 11), fixed axis limits covering the whole run."""
        ax = self.ax
        pts = np.concatenate(
            [self.horizons.reshape(-1, 3), self.lead_xyz, self.uav_xyz.reshape(-1, 3)]
        )
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        obstacles = _drawable(self.result)
        tops = [_top(o) for o in obstacles if math.isfinite(_top(o))]
        ztop = max([float(pts[:, 2].max()) + CLIP_MARGIN, *tops])
        # moving obstacles (velocity_mps) are redrawn where they are at every frame
        self.moving = [o for o in obstacles if o.moving]
        self.moving_art: list[Any] = []
        self.ztop = ztop
        for o in obstacles:
            if not o.moving:
                _surface(ax, o, ztop)
        lo = pts.min(axis=0)
        hi = pts.max(axis=0)
        t_end = float(self.result.uavs[0].t[self.uav_xyz.shape[1] - 1])
        for o in [*obstacles, *(m.at(t_end) for m in self.moving)]:
            lo[:2] = np.minimum(lo[:2], (o.x - o.radius, o.y - o.radius))
            hi[:2] = np.maximum(hi[:2], (o.x + o.radius, o.y + o.radius))
        zmin = min(0.0, float(lo[2]))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(zmin, ztop)
        span = max(hi[0] - lo[0], hi[1] - lo[1])
        box = (hi[0] - lo[0], hi[1] - lo[1], max(ztop - zmin, 0.3 * span))
        ax.set_box_aspect(box, zoom=ZOOM)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.set_zlabel("z (m)", fontsize=8)
        ax.tick_params(labelsize=7)

    def _line(self, *fmt: str, **style: Any) -> Any:
        """An empty 3-D line drawn over the obstacles (see :data:`FLIGHT_ZORDER`)."""
        return self.ax.plot([], [], [], *fmt, zorder=FLIGHT_ZORDER, **style)[0]

    def _artists(self) -> None:
        self.lead_trail = self._line(**LEADER_STYLE)
        self.lead_dot = self._line("x", color="grey", ms=6, label="virtual leader")
        self.links = self._line("k--", lw=0.7, label="formation (slot order)")
        self.trails, self.dots, self.plans = [], [], []
        for i, track in enumerate(self.result.uavs):
            c = uav_colour(i)
            self.trails.append(self._line(color=c, lw=1.0))
            self.dots.append(self._line("o", color=c, ms=4, label=track.name))
            self.plans.append(self._line(":", color=c, lw=1.0, marker=".", ms=2))
        self._line("k:", marker=".", ms=2, lw=1.0, label="command held over N_p")
        self.fig.legend(fontsize=6, loc="outside lower center", ncol=5)

    def update(self, k: int) -> list[Any]:
        """Move every artist to sample ``k``; returns them."""
        k0 = max(0, k - self.trail)
        lead = self.lead_xyz
        self.lead_trail.set_data_3d(*lead[k0 : k + 1].T)
        self.lead_dot.set_data_3d(*lead[k : k + 1].T)
        now = self.uav_xyz[:, k]
        ring = np.concatenate([now, now[:1]])
        self.links.set_data_3d(*ring.T)
        for i in range(now.shape[0]):
            self.trails[i].set_data_3d(*self.uav_xyz[i, k0 : k + 1].T)
            self.dots[i].set_data_3d(*now[i : i + 1].T)
            self.plans[i].set_data_3d(*self.horizons[i, k].T)
        t = float(self.result.uavs[0].t[k])
        for art in self.moving_art:
            art.remove()
        self.moving_art = [surface_artist(self.ax, o.at(t), self.ztop)[0] for o in self.moving]
        _title(self.fig, self.result, f"t = {t:5.1f} s")
        return [
            self.lead_trail,
            self.lead_dot,
            self.links,
            *self.trails,
            *self.dots,
            *self.plans,
            *self.moving_art,
        ]


def _gif_writer(fps: int) -> Any:
    """A Pillow GIF writer whose frames keep the small UAV markers' colours.

    matplotlib's ``PillowWriter`` leaves the RGB-to-palette conversion to Pillow's default
    (median cut weighted by pixel count), which maps the few pixels of a marker onto the
    nearest large-area colour (e.g. red UAV4 drawn magenta). Each frame is quantised here
    with maximum coverage instead (error below ~30 of 765 per pixel on the paper run).
    """
    from matplotlib.animation import AbstractMovieWriter  # deferred: matplotlib (heavy)
    from PIL import Image  # deferred: Pillow (heavy)

    class _GifWriter(AbstractMovieWriter):
        def setup(self, fig: Any, outfile: Any, dpi: float | None = None) -> None:
            super().setup(fig, outfile, dpi=dpi)
            self.frames: list[Any] = []

        def grab_frame(self, **savefig_kwargs: Any) -> None:
            buf = io.BytesIO()
            self.fig.savefig(buf, **{**savefig_kwargs, "format": "rgba", "dpi": self.dpi})
            rgba = Image.frombuffer("RGBA", self.frame_size, buf.getbuffer(), "raw", "RGBA", 0, 1)
            rgb = rgba.convert("RGB")
            self.frames.append(rgb.quantize(256, method=Image.Quantize.MAXCOVERAGE))

        def finish(self) -> None:
            first, *rest = self.frames
            duration = round(1000 / self.fps)
            first.save(self.outfile, save_all=True, append_images=rest, duration=duration, loop=0)

    return _GifWriter(fps=fps)


def _writer(fmt: str, fps: int) -> Any:
    """The movie writer of ``fmt``: ffmpeg (H.264) for mp4, :func:`_gif_writer` for gif."""
    if fmt == "mp4":
        from matplotlib.animation import FFMpegWriter  # deferred: matplotlib (heavy)

        return FFMpegWriter(fps=fps)
    return _gif_writer(fps)


def _output(directory: Path, out: str | os.PathLike[str] | None, fmt: str) -> Path:
    path = Path(out) if out is not None else directory / f"flight{_SUFFIX[fmt]}"
    if not path.parent.is_dir():
        raise ConfigurationError(f"directory {str(path.parent)!r} does not exist", "--out")
    return path


def animate(
    directory: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    fmt: str = "auto",
    fps: int = 10,
    every: int = 2,
) -> Path:
    """Write the 3-D animation of a result directory.

    Parameters
    ----------
    directory
        Result directory written by ``swarmpc run`` (``trajectory.csv``, ``leader.csv``,
        ``scenario.toml``).
    out
        Output file; default ``directory/flight.gif`` (or ``.mp4``).
    fmt
        ``"auto"``, ``"gif"`` or ``"mp4"`` (see :func:`resolve_format`).
    fps
        Frames per second, in :data:`FPS_RANGE`.
    every
        Draw every ``every``-th sample (>= 1): ``ceil(samples / every)`` frames.

    Returns
    -------
    Path
        The file written (atomically: a partial file is renamed only when complete).

    Raises
    ------
    ConfigurationError
        Bad option (named ``--fps``, ``--every``, ``--format``, ``--out``), or a directory
        that is missing or not a (complete) result directory.
    """
    _check_options(fps, every)
    chosen = resolve_format(fmt, out)
    d = result_directory(directory, ("scenario.toml", "trajectory.csv", "leader.csv"))
    path = _output(d, out, chosen)
    result = load_result(d)
    scenario = read_scenario(d)
    horizons = predicted_horizons(result, scenario.model, scenario.dt)
    frames = frame_indices(horizons.shape[1], every)
    scene = _Scene(result, horizons, scenario.dt)
    from matplotlib.animation import FuncAnimation  # deferred: matplotlib (heavy)

    anim = FuncAnimation(scene.fig, scene.update, frames=frames, blit=False, cache_frame_data=False)
    step = max(1, len(frames) // 10)

    def progress(i: int, n: int) -> None:
        if i % step == 0 or i == n - 1:
            log.info("frame %d/%d", i + 1, n)

    log.info("animating %d frames of %s (%s, %d fps)", len(frames), d, chosen, fps)
    partial = path.with_name(f".{path.stem}.partial{path.suffix}")
    try:
        anim.save(partial, writer=_writer(chosen, fps), dpi=DPI, progress_callback=progress)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path

"""The virtual leader: a pre-planned reference trajectory (paper section 2.3, Tables 2 and 3).

Assumption 3 of the paper gives the virtual leader the UAVs' motion model (eq. 3). Table 3 does
not prescribe commands for that model but the leader's speed, yaw *rate* and climb rate per time
interval, so here the kinematic part of eq. 3 is integrated exactly per sample with those rates
applied directly (no first-order lags):

Convention (sample-and-hold, the segment active at ``t_k`` rules ``[t_k, t_k + dt)``)
    Let ``seg(t_k)`` be the segment with ``t_start <= t_k < t_end`` (``t_k = k * dt``; after the
    last segment the last one is held). The leader state at sample ``k`` is
    ``X_r(k) = [x_k, y_k, v_k, psi_k, z_k, lambda_k]`` with

    * ``v_k = seg(t_k).v`` and ``lambda_k = seg(t_k).climb_rate`` (the *current* segment's
      values, so a change of segment at ``t_k`` is already visible at sample ``k``);
    * ``x_{k+1} = x_k + v_k dt sin(psi_k)``, ``y_{k+1} = y_k + v_k dt cos(psi_k)``,
      ``z_{k+1} = z_k + lambda_k dt`` (eq. 3, first three rows; yaw from +Y towards +X);
    * ``psi_{k+1} = psi_k + seg(t_k).yaw_rate dt`` (yaw is not wrapped; docs/paper_reading.md,
      eq. 3).

    Hence with Table 3 at ``dt = 0.5 s`` the climb at 4 m/s on ``[47, 50.5)`` acts on the seven
    samples ``t = 47.0, 47.5, ..., 50.0`` and ``z(50.5) = 10 + 7 * 0.5 * 4 = 24`` m exactly.

A sample time ``t_k`` is matched against segment boundaries with a tolerance of
``1e-9 * max(1, |t_k|)`` so that ``k * dt`` rounding (e.g. ``dt = 0.1``) never moves a boundary
by one sample.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError

__all__ = ["LeaderSegment", "VirtualLeader"]

_REL_TOL = 1e-9

# indices into the leader state [x, y, v, psi, z, lambda] (the paper's order, section 2.2)
_X, _Y, _V, _PSI, _Z, _LAMBDA = range(6)
#: indices of the leader's position (x, y, z) in its state; the leader's state has this layout
#: whatever motion model the UAVs fly
LEADER_POSITION = (_X, _Y, _Z)


def _tol(t: float) -> float:
    return _REL_TOL * max(1.0, abs(t))


@dataclasses.dataclass(frozen=True, kw_only=True)
class LeaderSegment:
    """One row of Table 3: constant speed, yaw rate and climb rate over ``[t_start, t_end)``.

    Parameters
    ----------
    t_start, t_end
        Interval (s); ``t_end > t_start``.
    v
        Horizontal speed (m/s), ``>= 0``.
    yaw_rate
        Yaw rate (rad/s); positive turns from +Y towards +X (Table 3 prints deg/s).
    climb_rate
        Vertical speed lambda (m/s), positive up.

    Raises
    ------
    ConfigurationError
        If a value is not finite, ``t_end <= t_start`` or ``v < 0`` (path ``leader.segments``).
    """

    t_start: float
    t_end: float
    v: float
    yaw_rate: float
    climb_rate: float

    def __post_init__(self) -> None:
        path = "leader.segments"
        for name in ("t_start", "t_end", "v", "yaw_rate", "climb_rate"):
            value = getattr(self, name)
            try:
                ok = math.isfinite(float(value))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ConfigurationError(f"{name} must be a finite number, got {value!r}", path)
            object.__setattr__(self, name, float(value))
        if not self.t_end > self.t_start:
            raise ConfigurationError(
                f"t_end must be greater than t_start, got t_start={self.t_start!r}, "
                f"t_end={self.t_end!r}",
                path,
            )
        if self.v < 0.0:
            raise ConfigurationError(f"v must be >= 0 m/s, got {self.v!r}", path)

    @property
    def duration(self) -> float:
        """Length of the interval (s)."""
        return self.t_end - self.t_start


class VirtualLeader:
    """The virtual leader's trajectory, integrated from its segments (Tables 2 and 3).

    See the module docstring for the exact sample-and-hold convention.

    Parameters
    ----------
    initial
        Initial state ``[x, y, v, psi, z, lambda]``, shape (6,), in (m, m, m/s, rad, m, m/s);
        psi is measured from +Y towards +X (Table 2: ``[10, 110, 10, radians(100), 10, 0]``).
        Under the convention the speed and vertical speed at every sample are the active
        segment's, so ``initial[2]`` and ``initial[5]`` must equal the first segment's ``v`` and
        ``climb_rate`` (within 1e-9); they are checked, not silently replaced.
    segments
        Contiguous, ordered segments: the first starts at 0 s and each ``t_start`` equals the
        previous ``t_end`` (within ``1e-9 * max(1, |t|)``). After the last segment its rates are
        held.
    dt
        Sample period tau (s), positive (paper: 0.5 s).

    Raises
    ------
    ConfigurationError
        On a malformed initial state, empty / unordered / non-contiguous segments, or a bad
        ``dt``.

    Notes
    -----
    The trajectory is computed lazily and cached; it is extended (with amortised doubling) when a
    later sample is requested. Returned arrays are copies.
    """

    def __init__(self, initial: np.ndarray, segments: Sequence[LeaderSegment], dt: float):
        try:
            dt_f = float(dt)
        except (TypeError, ValueError):
            dt_f = math.nan
        if not (math.isfinite(dt_f) and dt_f > 0.0):
            raise ConfigurationError(f"must be a positive finite number (s), got {dt!r}", "dt")
        self._dt = dt_f

        try:
            x0 = np.array(initial, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                f"must be 6 numbers [x, y, v, psi, z, lambda], got {initial!r}", "leader.initial"
            ) from exc
        if x0.shape != (6,):
            raise ConfigurationError(
                f"must have shape (6,) = [x, y, v, psi, z, lambda], got shape {x0.shape}",
                "leader.initial",
            )
        if not np.all(np.isfinite(x0)):
            raise ConfigurationError(f"must be finite, got {x0.tolist()}", "leader.initial")

        segs = tuple(segments)
        if not segs:
            raise ConfigurationError("at least one segment is required", "leader.segments")
        for i, seg in enumerate(segs):
            if not isinstance(seg, LeaderSegment):
                raise ConfigurationError(
                    f"must be a LeaderSegment, got {type(seg).__name__}", f"leader.segments[{i}]"
                )
        if abs(segs[0].t_start) > _tol(0.0):
            raise ConfigurationError(
                f"the first segment must start at 0 s, got t_start={segs[0].t_start!r}",
                "leader.segments[0].t_start",
            )
        for i in range(1, len(segs)):
            prev_end = segs[i - 1].t_end
            if abs(segs[i].t_start - prev_end) > _tol(prev_end):
                raise ConfigurationError(
                    "segments must be contiguous and ordered: t_start must equal the previous "
                    f"segment's t_end={prev_end!r}, got t_start={segs[i].t_start!r}",
                    f"leader.segments[{i}].t_start",
                )
        first = segs[0]
        if abs(x0[_V] - first.v) > _REL_TOL * max(1.0, abs(first.v)):
            raise ConfigurationError(
                f"initial speed v={x0[_V]!r} m/s differs from the first segment's v={first.v!r}; "
                "the leader's speed at every sample is its active segment's",
                "leader.initial",
            )
        if abs(x0[_LAMBDA] - first.climb_rate) > _REL_TOL * max(1.0, abs(first.climb_rate)):
            raise ConfigurationError(
                f"initial vertical speed lambda={x0[_LAMBDA]!r} m/s differs from the first "
                f"segment's climb_rate={first.climb_rate!r}; the leader's vertical speed at every "
                "sample is its active segment's",
                "leader.initial",
            )

        self._initial = x0
        self._initial.setflags(write=False)
        self._segments = segs
        self._starts = np.array([s.t_start for s in segs])
        self._v = np.array([s.v for s in segs])
        self._yaw_rate = np.array([s.yaw_rate for s in segs])
        self._climb = np.array([s.climb_rate for s in segs])
        self._traj = np.empty((0, 6))

    # ------------------------------------------------------------------ properties
    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return self._dt

    @property
    def initial(self) -> np.ndarray:
        """Initial state ``[x, y, v, psi, z, lambda]``, shape (6,) (read-only)."""
        return self._initial

    @property
    def segments(self) -> tuple[LeaderSegment, ...]:
        """The segments, in time order."""
        return self._segments

    @property
    def end_time(self) -> float:
        """``t_end`` of the last segment (s); beyond it the last segment's rates are held."""
        return self._segments[-1].t_end

    # ------------------------------------------------------------------ look-ups
    def _segment_indices(self, t: np.ndarray) -> np.ndarray:
        """Index of the segment active at each time in ``t`` (last one held after the end)."""
        tol = _REL_TOL * np.maximum(1.0, np.abs(t))
        idx = np.searchsorted(self._starts, t + tol, side="right") - 1
        return np.clip(idx, 0, len(self._segments) - 1)

    def segment_at(self, t: float) -> LeaderSegment:
        """The segment active at time ``t`` (s), ``t >= 0``; the last one after its end."""
        t = float(t)
        if not (math.isfinite(t) and t >= -_tol(t)):
            raise ConfigurationError(f"time must be finite and >= 0 s, got {t!r}", "t")
        return self._segments[int(self._segment_indices(np.array([t]))[0])]

    def _extend(self, n: int) -> None:
        """Make the cache hold at least samples ``0 .. n-1``."""
        have = self._traj.shape[0]
        if n <= have:
            return
        n_new = max(n, 2 * have, 64)
        k = np.arange(n_new)
        seg = self._segment_indices(k * self._dt)
        v = self._v[seg]
        lam = self._climb[seg]
        x0 = self._initial
        # psi_k = psi_0 + sum_{j<k} yaw_rate_j dt, then positions from the psi / v / lambda at j<k
        psi = np.empty(n_new)
        psi[0] = x0[_PSI]
        psi[1:] = x0[_PSI] + np.cumsum(self._yaw_rate[seg[:-1]] * self._dt)
        traj = np.empty((n_new, 6))
        for col, start, incr in (
            (_X, x0[_X], v[:-1] * self._dt * np.sin(psi[:-1])),
            (_Y, x0[_Y], v[:-1] * self._dt * np.cos(psi[:-1])),
            (_Z, x0[_Z], lam[:-1] * self._dt),
        ):
            traj[0, col] = start
            traj[1:, col] = start + np.cumsum(incr)
        traj[:, _V] = v
        traj[:, _PSI] = psi
        traj[:, _LAMBDA] = lam
        traj.setflags(write=False)
        self._traj = traj

    def state_at_sample(self, k: int) -> np.ndarray:
        """Leader state at sample ``k`` (``t = k * dt``).

        Parameters
        ----------
        k
            Sample index, ``k >= 0``.

        Returns
        -------
        numpy.ndarray
            ``[x, y, v, psi, z, lambda]``, shape (6,), in (m, m, m/s, rad, m, m/s).
        """
        if isinstance(k, bool) or int(k) != k or k < 0:
            raise ConfigurationError(f"sample index must be an integer >= 0, got {k!r}", "k")
        k = int(k)
        self._extend(k + 1)
        return self._traj[k].copy()

    def states(self, n: int) -> np.ndarray:
        """Leader states at samples ``0 .. n-1``.

        Returns
        -------
        numpy.ndarray
            Shape (n, 6), rows ``[x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s).
        """
        if isinstance(n, bool) or int(n) != n or n < 0:
            raise ConfigurationError(f"number of samples must be an integer >= 0, got {n!r}", "n")
        n = int(n)
        self._extend(n)
        return self._traj[:n].copy()

    def states_between(self, k0: int, k1: int) -> np.ndarray:
        """Leader states at samples ``k0 .. k1-1`` (e.g. an MPC prediction horizon).

        Returns
        -------
        numpy.ndarray
            Shape (k1 - k0, 6), rows ``[x, y, v, psi, z, lambda]``.
        """
        if int(k0) != k0 or int(k1) != k1 or k0 < 0 or k1 < k0:
            raise ConfigurationError(
                f"need integers 0 <= k0 <= k1, got k0={k0!r}, k1={k1!r}", "k0, k1"
            )
        self._extend(int(k1))
        return self._traj[int(k0) : int(k1)].copy()

    def state_at(self, t: float) -> np.ndarray:
        """Leader state at time ``t`` (s), ``t >= 0``.

        If ``t`` is a multiple of ``dt`` within a relative tolerance of 1e-9 the sample itself is
        returned (bit-identical to :meth:`state_at_sample`); otherwise every component is
        interpolated linearly between the two neighbouring samples. Between samples this is an
        approximation: it is not the sample-and-hold motion (speed and climb rate jump at samples,
        and positions move along a straight chord, not an arc).

        Returns
        -------
        numpy.ndarray
            ``[x, y, v, psi, z, lambda]``, shape (6,).
        """
        t = float(t)
        if not (math.isfinite(t) and t >= -_tol(t)):
            raise ConfigurationError(f"time must be finite and >= 0 s, got {t!r}", "t")
        s = max(t, 0.0) / self._dt
        k = round(s)
        if abs(s - k) <= _REL_TOL * max(1.0, abs(s)):
            return self.state_at_sample(int(k))
        k0 = math.floor(s)
        w = s - k0
        self._extend(k0 + 2)
        return (1.0 - w) * self._traj[k0] + w * self._traj[k0 + 1]

    def __repr__(self) -> str:
        return (
            f"VirtualLeader(initial={self._initial.tolist()}, "
            f"segments={len(self._segments)}, dt={self._dt})"
        )

"""Formation schedule (Table 4) and the desired UAV states relative to the leader (eq. 6).

Body frame of the virtual leader (paper section 2.3, Figure 3): ``O_r Y_r`` is along the leader's
horizontal velocity, ``O_r X_r`` to its right, ``O_r Z_r`` parallel to ``OZ`` (up). A formation
offset ``(x_rd, y_rd, z_rd)`` (m) is expressed in that frame.

Eq. 6, as printed::

    [x_d]   [x_r]   [ cos psi_r   sin psi_r   0 ] [x_rd]
    [y_d] = [y_r] + [-sin psi_r   cos psi_r   0 ] [y_rd]
    [z_d]   [z_r]   [     0           0       1 ] [z_rd]

With psi measured from +Y towards +X (eq. 3) the leader's heading is ``(sin psi, cos psi)``, so the
second column of the matrix maps ``y_rd`` onto the heading (ahead), and the first column
``(cos psi, -sin psi)`` is the heading turned 90 deg clockwise seen from above, i.e. the leader's
right: eq. 6 as printed is consistent with Figure 3 (``x_rd > 0`` is to the right).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from swarmpc.framework.core.errors import ConfigurationError

__all__ = ["FormationPhase", "FormationSchedule", "desired_positions", "desired_states"]

_REL_TOL = 1e-9


def _tol(t: float) -> float:
    return _REL_TOL * max(1.0, abs(t))


@dataclasses.dataclass(frozen=True, kw_only=True, eq=False)
class FormationPhase:
    """One row of Table 4: a formation shape held over ``[t_start, t_end)``.

    Parameters
    ----------
    t_start, t_end
        Interval (s), ``t_end > t_start``.
    shape
        Label of the shape (e.g. ``"hexagon"``, ``"triangle"``); informational.
    offsets
        Body-frame offsets ``(x_rd, y_rd, z_rd)`` (m) of each UAV, shape (n_uav, 3), in the
        leader's frame (x right, y ahead, z up; eq. 6). Stored as a read-only float array.

    Notes
    -----
    Equality and hashing compare ``t_start``, ``t_end``, ``shape`` and the offset values, so
    phases can be used as dict keys despite holding an array.

    Raises
    ------
    ConfigurationError
        If a time is not finite, ``t_end <= t_start``, ``shape`` is not a non-empty string, or
        ``offsets`` is not a finite (n_uav, 3) array with ``n_uav >= 1`` (path ``formation.*``;
        :class:`FormationSchedule` reports cross-phase problems with the phase index).
    """

    t_start: float
    t_end: float
    shape: str
    offsets: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t_start", "t_end"):
            value = getattr(self, name)
            try:
                ok = math.isfinite(float(value))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ConfigurationError(
                    f"must be a finite time in seconds, got {value!r}", f"formation.{name}"
                )
            object.__setattr__(self, name, float(value))
        if not self.t_end > self.t_start:
            raise ConfigurationError(
                f"must be greater than t_start={self.t_start!r}, got {self.t_end!r}",
                "formation.t_end",
            )
        if not isinstance(self.shape, str) or not self.shape:
            raise ConfigurationError(
                f"must be a non-empty label such as 'hexagon', got {self.shape!r}",
                "formation.shape",
            )
        try:
            off = np.array(self.offsets, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(
                "must be a list of (x_rd, y_rd, z_rd) triples in metres", "formation.offsets"
            ) from exc
        if off.ndim != 2 or off.shape[1] != 3 or off.shape[0] < 1:
            raise ConfigurationError(
                "must have shape (n_uav, 3): one (x_rd, y_rd, z_rd) triple per UAV, "
                f"got shape {off.shape}",
                "formation.offsets",
            )
        if not np.all(np.isfinite(off)):
            raise ConfigurationError(
                f"must be finite numbers (m), got {off.tolist()}", "formation.offsets"
            )
        off.setflags(write=False)
        object.__setattr__(self, "offsets", off)

    @property
    def n_uav(self) -> int:
        """Number of UAVs in the formation."""
        return int(self.offsets.shape[0])

    def _key(self) -> tuple:
        return (self.t_start, self.t_end, self.shape, tuple(map(tuple, self.offsets.tolist())))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FormationPhase):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())


class FormationSchedule:
    """Piecewise-constant formation over time (Table 4).

    Parameters
    ----------
    phases
        Contiguous, ordered phases: the first starts at 0 s, each ``t_start`` equals the previous
        ``t_end`` (within ``1e-9 * max(1, |t|)``), all with the same number of UAVs.
    duration
        Simulated time (s); the last phase must end at or after it (paper: 100 s).

    Raises
    ------
    ConfigurationError
        With paths ``formation``, ``formation[i].t_start``, ``formation[i].t_end``,
        ``formation[i].offsets`` or ``duration``.

    Notes
    -----
    :meth:`phase_at` uses half-open intervals ``[t_start, t_end)`` except for the last phase,
    which is closed and, beyond its ``t_end`` (an MPC horizon looking past the end of the run),
    held. Times are compared with a tolerance of ``1e-9 * max(1, |t|)``, so ``t = k * dt`` that
    rounds just below a change time already gets the new phase.
    """

    def __init__(self, phases: Sequence[FormationPhase], duration: float):
        try:
            dur = float(duration)
        except (TypeError, ValueError):
            dur = math.nan
        if not (math.isfinite(dur) and dur > 0.0):
            raise ConfigurationError(
                f"must be a positive finite time in seconds, got {duration!r}", "duration"
            )
        ph = tuple(phases)
        if not ph:
            raise ConfigurationError("at least one formation phase is required", "formation")
        for i, p in enumerate(ph):
            if not isinstance(p, FormationPhase):
                raise ConfigurationError(
                    f"must be a FormationPhase, got {type(p).__name__}", f"formation[{i}]"
                )
        if abs(ph[0].t_start) > _tol(0.0):
            raise ConfigurationError(
                f"the first phase must start at 0 s, got {ph[0].t_start!r}",
                "formation[0].t_start",
            )
        n_uav = ph[0].n_uav
        for i, p in enumerate(ph):
            if i > 0:
                prev_end = ph[i - 1].t_end
                if abs(p.t_start - prev_end) > _tol(prev_end):
                    raise ConfigurationError(
                        "phases must be contiguous and ordered: t_start must equal the previous "
                        f"phase's t_end={prev_end!r}, got {p.t_start!r}",
                        f"formation[{i}].t_start",
                    )
            if p.n_uav != n_uav:
                raise ConfigurationError(
                    f"every phase must have the same number of UAVs as formation[0] ({n_uav}), "
                    f"got {p.n_uav}",
                    f"formation[{i}].offsets",
                )
            if not np.all(np.isfinite(p.offsets)):
                raise ConfigurationError("offsets must be finite (m)", f"formation[{i}].offsets")
        last = len(ph) - 1
        if ph[last].t_end < dur - _tol(dur):
            raise ConfigurationError(
                f"the last phase must end at or after duration={dur!r} s, got {ph[last].t_end!r}",
                f"formation[{last}].t_end",
            )
        self._phases = ph
        self._duration = dur
        self._n_uav = n_uav
        self._starts = np.array([p.t_start for p in ph])

    @property
    def phases(self) -> tuple[FormationPhase, ...]:
        """The phases, in time order."""
        return self._phases

    @property
    def duration(self) -> float:
        """Simulated time (s)."""
        return self._duration

    @property
    def n_uav(self) -> int:
        """Number of UAVs."""
        return self._n_uav

    @property
    def change_times(self) -> tuple[float, ...]:
        """Times (s) at which the formation changes: ``t_start`` of every phase after the first."""
        return tuple(p.t_start for p in self._phases[1:])

    def _indices(self, t: np.ndarray) -> np.ndarray:
        if not np.all(np.isfinite(t)) or np.any(t < -_REL_TOL * np.maximum(1.0, np.abs(t))):
            raise ConfigurationError(f"times must be finite and >= 0 s, got {t.tolist()}", "t")
        tol = _REL_TOL * np.maximum(1.0, np.abs(t))
        idx = np.searchsorted(self._starts, t + tol, side="right") - 1
        return np.clip(idx, 0, len(self._phases) - 1)

    def phase_at(self, t: float) -> FormationPhase:
        """The phase active at time ``t`` (s), ``t >= 0`` (the last one is held after its end)."""
        return self._phases[int(self._indices(np.array([float(t)]))[0])]

    def offsets_at(self, t: float) -> np.ndarray:
        """Body-frame offsets at time ``t`` (s), shape (n_uav, 3), m (read-only array)."""
        return self.phase_at(t).offsets

    def offsets_over(self, times: ArrayLike) -> np.ndarray:
        """Body-frame offsets at each of ``times`` (s), shape (len(times), n_uav, 3), m.

        Useful for a prediction horizon that straddles a change time; the result broadcasts
        with leader states of shape (len(times), 6) in :func:`desired_positions`.
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if t.ndim != 1:
            raise ConfigurationError(f"times must be 1-D, got shape {t.shape}", "t")
        stacked = np.stack([p.offsets for p in self._phases])
        return stacked[self._indices(t)]

    def __repr__(self) -> str:
        shapes = ", ".join(f"{p.shape}[{p.t_start:g},{p.t_end:g})" for p in self._phases)
        return f"FormationSchedule({shapes}; n_uav={self._n_uav}, duration={self._duration:g})"


def _split_leader(leader_state: ArrayLike) -> np.ndarray:
    ls = np.asarray(leader_state, dtype=float)
    if ls.ndim < 1 or ls.shape[-1] != 6:
        raise ConfigurationError(
            f"leader state must have shape (..., 6) = [x, y, v, psi, z, lambda], got {ls.shape}",
            "leader_state",
        )
    return ls


def desired_positions(leader_state: ArrayLike, offsets: ArrayLike) -> np.ndarray:
    """Anticipated positions of the UAVs, eq. 6 exactly as printed.

    ``x_d = x_r + cos(psi_r) x_rd + sin(psi_r) y_rd``,
    ``y_d = y_r - sin(psi_r) x_rd + cos(psi_r) y_rd``,
    ``z_d = z_r + z_rd``.

    With psi from +Y towards +X this places ``y_rd`` ahead along the leader's horizontal
    velocity and ``x_rd`` to its right (see the module docstring).

    Parameters
    ----------
    leader_state
        Leader state(s) ``[x, y, v, psi, z, lambda]``, shape (..., 6) (m, m, m/s, rad, m, m/s).
    offsets
        Body-frame offsets ``(x_rd, y_rd, z_rd)`` (m), shape (n_uav, 3), or (..., n_uav, 3)
        broadcastable against the leader's leading dimensions (per-time offsets).

    Returns
    -------
    numpy.ndarray
        Shape (..., n_uav, 3): ``(x_d, y_d, z_d)`` (m) of every UAV.
    """
    ls = _split_leader(leader_state)
    off = np.asarray(offsets, dtype=float)
    if off.ndim < 2 or off.shape[-1] != 3:
        raise ConfigurationError(
            f"offsets must have shape (n_uav, 3) or (..., n_uav, 3), got {off.shape}", "offsets"
        )
    psi = ls[..., 3, None]
    c = np.cos(psi)
    s = np.sin(psi)
    ox, oy, oz = off[..., 0], off[..., 1], off[..., 2]
    xd = ls[..., 0, None] + c * ox + s * oy
    yd = ls[..., 1, None] - s * ox + c * oy
    zd = ls[..., 4, None] + oz
    return np.stack(np.broadcast_arrays(xd, yd, zd), axis=-1)


def desired_states(leader_state: ArrayLike, offsets: ArrayLike) -> np.ndarray:
    """Anticipated positions and yaw of the UAVs (eq. 6; the desired yaw is the leader's).

    Parameters
    ----------
    leader_state
        Shape (..., 6), ``[x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s).
    offsets
        Shape (n_uav, 3) or (..., n_uav, 3), body-frame offsets (m).

    Returns
    -------
    numpy.ndarray
        Shape (..., n_uav, 4): columns ``x_d, y_d, z_d`` (m) and ``psi_d = psi_r`` (rad), the
        targets of the errors of eqs. 7-8.
    """
    pos = desired_positions(leader_state, offsets)
    ls = _split_leader(leader_state)
    psi = np.broadcast_to(ls[..., 3, None], pos.shape[:-1])
    return np.concatenate([pos, psi[..., None]], axis=-1)

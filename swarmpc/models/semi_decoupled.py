"""The semi-decoupled 6-state UAV model of the paper (eq. 3, eq. 5, Tables 5 and 7).

State ``X = [x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s), the paper's order (section
2.2); control ``U = [v_c, psi_c, z_c]`` (m/s, rad, m). Yaw is measured from +Y towards +X and
is not wrapped (docs/paper_reading.md, eq. 3).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.mathops import cos, fmax, fmin, select, sin, specialise  # noqa: F401  (re-bound by specialise)
from swarmpc.framework.core.protocols import MotionModel
from swarmpc.framework.core.schema import check_keys, number

_DEG = math.pi / 180.0
#: scenario key -> (dataclass field, factor to SI)
_CONFIG_KEYS: dict[str, tuple[str, float]] = {
    "beta_v_s": ("beta_v", 1.0),
    "beta_psi_s": ("beta_psi", 1.0),
    "beta_z_s": ("beta_z", 1.0),
    "beta_lambda_s": ("beta_lambda", 1.0),
    "v_min_mps": ("v_min", 1.0),
    "v_max_mps": ("v_max", 1.0),
    "psi_min_deg": ("psi_min", _DEG),
    "psi_max_deg": ("psi_max", _DEG),
    "lambda_min_mps": ("lambda_min", 1.0),
    "lambda_max_mps": ("lambda_max", 1.0),
    "dv_max_mps2": ("dv_max", 1.0),
    "dpsi_max_degps": ("dpsi_max", _DEG),
    "dlambda_max_mps2": ("dlambda_max", 1.0),
}

# indices into the model parameter vector mp (see SemiDecoupledModel.parameter_vector)
_TAU, _BV, _BPSI, _BZ, _BL = 0, 1, 2, 3, 4
_VMIN, _VMAX, _PSIMIN, _PSIMAX, _ENFPSI, _LMIN, _LMAX = 5, 6, 7, 8, 9, 10, 11
_DV, _DPSI, _DL = 12, 13, 14


@dataclasses.dataclass(frozen=True, kw_only=True)
class SemiDecoupledModel(MotionModel):
    """Eq. 3 with the time constants of Table 7 and the bounds / rate limits of Table 5.

    Parameters
    ----------
    beta_v, beta_psi, beta_z, beta_lambda
        Time constants (s) of horizontal speed, yaw, altitude and vertical speed (Table 7:
        1, 0.75, 1, 0.3).
    v_min, v_max
        Horizontal speed bounds (m/s), Table 5: 5, 15.
    psi_min, psi_max
        Yaw bounds (rad), Table 5: 0, 2 pi. Only enforced when ``enforce_yaw_bounds``.
    enforce_yaw_bounds
        The paper lets psi go negative (unwrapped; docs/paper_reading.md, Table 5); default
        False.
    lambda_min, lambda_max
        Vertical speed bounds (m/s), Table 5: -5, 5.
    dv_max, dpsi_max, dlambda_max
        Rate limits of eq. 5: 4 m/s^2, 10 deg/s (stored in rad/s), 4 m/s^2.
    """

    name: ClassVar[str] = "semi_decoupled"
    state_names: ClassVar[tuple[str, ...]] = ("x", "y", "v", "psi", "z", "lambda")
    control_names: ClassVar[tuple[str, ...]] = ("v_cmd", "psi_cmd", "z_cmd")
    position_indices: ClassVar[tuple[int, int, int]] = (0, 1, 4)
    yaw_index: ClassVar[int] = 3
    position_delay_steps: ClassVar[int] = 1
    n_constraint_rows: ClassVar[int] = 12
    constraint_row_names: ClassVar[tuple[str, ...]] = (
        "dv/dt <= dv_max",
        "-dv/dt <= dv_max",
        "dpsi/dt <= dpsi_max",
        "-dpsi/dt <= dpsi_max",
        "dlambda/dt <= dlambda_max",
        "-dlambda/dt <= dlambda_max",
        "v >= v_min",
        "v <= v_max",
        "lambda >= lambda_min",
        "lambda <= lambda_max",
        "psi >= psi_min",
        "psi <= psi_max",
    )

    beta_v: float = 1.0
    beta_psi: float = 0.75
    beta_z: float = 1.0
    beta_lambda: float = 0.3
    v_min: float = 5.0
    v_max: float = 15.0
    psi_min: float = 0.0
    psi_max: float = 2.0 * math.pi
    enforce_yaw_bounds: bool = False
    lambda_min: float = -5.0
    lambda_max: float = 5.0
    dv_max: float = 4.0
    dpsi_max: float = math.radians(10.0)
    dlambda_max: float = 4.0

    def __post_init__(self) -> None:
        for f in ("beta_v", "beta_psi", "beta_z", "beta_lambda", "dv_max", "dpsi_max"):
            if not (getattr(self, f) > 0 and math.isfinite(getattr(self, f))):
                raise ConfigurationError(
                    f"must be a positive finite number, got {getattr(self, f)!r}", f
                )
        if not self.dlambda_max > 0:
            raise ConfigurationError("must be positive", "dlambda_max")
        for lo, hi in (("v_min", "v_max"), ("lambda_min", "lambda_max"), ("psi_min", "psi_max")):
            if not getattr(self, lo) < getattr(self, hi):
                raise ConfigurationError(
                    f"must be below {hi} ({getattr(self, hi)}), got {getattr(self, lo)}", lo
                )

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str = "model") -> SemiDecoupledModel:
        """Build from the ``[model]`` table of a scenario (keys with explicit units)."""
        check_keys(table, set(_CONFIG_KEYS) | {"kind", "enforce_yaw_bounds"}, path)
        kwargs: dict[str, Any] = {}
        for key, (field, scale) in _CONFIG_KEYS.items():
            if key in table:
                kwargs[field] = number(table, key, path) * scale
        if "enforce_yaw_bounds" in table:
            v = table["enforce_yaw_bounds"]
            if not isinstance(v, bool):
                raise ConfigurationError(
                    f"must be true or false, got {v!r}", f"{path}.enforce_yaw_bounds"
                )
            kwargs["enforce_yaw_bounds"] = v
        try:
            return cls(**kwargs)
        except Exception as exc:  # re-raise with the scenario path
            if isinstance(exc, ConfigurationError) and exc.path:
                inv = {f: k for k, (f, _) in _CONFIG_KEYS.items()}
                raise ConfigurationError(
                    exc.reason, f"{path}.{inv.get(exc.path, exc.path)}"
                ) from None
            raise

    def to_config(self) -> dict[str, Any]:
        """The ``[model]`` table that :meth:`from_config` reads back unchanged."""
        out: dict[str, Any] = {"kind": self.name}
        for key, (field, scale) in _CONFIG_KEYS.items():
            out[key] = getattr(self, field) / scale
        out["enforce_yaw_bounds"] = self.enforce_yaw_bounds
        return out

    @classmethod
    def example_state(cls) -> np.ndarray:
        """A state inside every bound (contract tests): x, y, v, psi, z, lambda."""
        return np.array([0.0, 0.0, 10.0, 0.5, 10.0, 0.0])

    def parameter_vector(self, dt: float) -> np.ndarray:
        """``mp`` = [tau, beta_v, beta_psi, beta_z, beta_lambda, v_min, v_max, psi_min, psi_max,
        enforce_yaw_bounds, lambda_min, lambda_max, dv_max, dpsi_max, dlambda_max]."""
        return np.array(
            [
                dt,
                self.beta_v,
                self.beta_psi,
                self.beta_z,
                self.beta_lambda,
                self.v_min,
                self.v_max,
                self.psi_min,
                self.psi_max,
                1.0 if self.enforce_yaw_bounds else 0.0,
                self.lambda_min,
                self.lambda_max,
                self.dv_max,
                self.dpsi_max,
                self.dlambda_max,
            ],
            dtype=float,
        )

    @staticmethod
    def step(x, u, mp):
        """Eq. 3: one sample of the semi-decoupled model.

        The lambda update uses z(k) (docs/paper_reading.md, eq. 3).
        """
        tau = mp[0]
        return (
            x[0] + x[2] * tau * sin(x[3]),
            x[1] + x[2] * tau * cos(x[3]),
            x[2] + (u[0] - x[2]) * tau / mp[1],
            x[3] + (u[1] - x[3]) * tau / mp[2],
            x[4] + x[5] * tau,
            x[5] + (u[2] - x[4]) * tau / mp[3] - x[5] * tau / mp[4],
        )

    @staticmethod
    def continuation(x, u_last, x_last, mp):
        """Safety continuation beyond N_p (docs/safety.md): the speed command held, the yaw and
        altitude commands held *relative* to the state, so that a turn goes on at a constant
        rate and a climb at a constant vertical speed (eq. 3: psi' - psi and lambda follow
        psi_c - psi and z_c - z). Holding the absolute commands (eq. 9) would end every turn
        and level every climb off within a few samples.

        The held speed command is not clipped to [v_min, v_max]: a plan that ends on a speed
        command below v_min (the bottom of eq. 5's box when v > v_min) breaks eq. 5 in its
        continuation, which keeps the UAVs from braking to v_min in front of obstacles. Tried
        and measured (docs/safety.md): clipping it made such plans feasible and turned a
        certified flight among unlimited-height trees into a protection-zone intrusion.
        """
        return (u_last[0], x[3] + (u_last[1] - x_last[3]), x[4] + (u_last[2] - x_last[4]))

    @staticmethod
    def constraint_rows(x, xn, u, mp):
        """Eq. 5 as rows ``g <= 0``: rates of v, psi, lambda, then bounds of the next state."""
        tau = mp[0]
        rv = (xn[2] - x[2]) / tau
        rpsi = (xn[3] - x[3]) / tau
        rl = (xn[5] - x[5]) / tau
        enforce = mp[9] > 0.5
        return (
            rv - mp[12],
            -rv - mp[12],
            rpsi - mp[13],
            -rpsi - mp[13],
            rl - mp[14],
            -rl - mp[14],
            mp[5] - xn[2],
            xn[2] - mp[6],
            mp[10] - xn[5],
            xn[5] - mp[11],
            select(enforce, mp[7] - xn[3], -1.0),
            select(enforce, xn[3] - mp[8], -1.0),
        )

    @staticmethod
    def control_box(x, mp):
        """State-dependent admissible control box (docs/paper_reading.md, eq. 5).

        With eq. 3 the rate limits are boxes on the command given the state:
        ``|v_c - v| <= beta_v dv_max``, ``|psi_c - psi| <= beta_psi dpsi_max`` and
        ``|(z_c - z)/beta_z - lambda/beta_lambda| <= dlambda_max``; intersected with the
        commands that keep v(k+1) and lambda(k+1) inside their bounds. When the state is
        already outside its bounds the box collapses to its nearest admissible point.
        """
        tau = mp[0]
        bv = mp[1]
        bpsi = mp[2]
        bz = mp[3]
        bl = mp[4]
        v = x[2]
        psi = x[3]
        z = x[4]
        lam = x[5]
        v_lo = fmax(v - bv * mp[12], v + (mp[5] - v) * bv / tau)
        v_hi = fmin(v + bv * mp[12], v + (mp[6] - v) * bv / tau)
        v_hi = fmax(v_hi, v_lo)
        enforce = mp[9] > 0.5
        p_lo = psi - bpsi * mp[13]
        p_hi = psi + bpsi * mp[13]
        p_lo = select(enforce, fmax(p_lo, psi + (mp[7] - psi) * bpsi / tau), p_lo)
        p_hi = select(enforce, fmin(p_hi, psi + (mp[8] - psi) * bpsi / tau), p_hi)
        p_hi = fmax(p_hi, p_lo)
        keep = lam * (1.0 - tau / bl)
        z_lo = fmax(z + bz * (lam / bl - mp[14]), z + bz / tau * (mp[10] - keep))
        z_hi = fmin(z + bz * (lam / bl + mp[14]), z + bz / tau * (mp[11] - keep))
        z_hi = fmax(z_hi, z_lo)
        return (v_lo, v_hi, p_lo, p_hi, z_lo, z_hi)

    # --- margins for measurement errors and stale plans (swarmpc.framework.mission.faults) -------
    def tightened(self, position_error_m: float, dt: float) -> SemiDecoupledModel:
        """The model to plan with when the measured position is off by up to
        ``position_error_m`` per axis, so that eq. 5 and Table 5 hold on the *true* state.

        The admissible box of eq. 5 (:meth:`control_box`) is computed at the measured state
        ``x^ = x + e`` (only x, y, z are measured with an error; v, psi, lambda are not).
        Through eq. 3:

        * ``v(k+1) = v + (v_c - v) tau / beta_v`` and ``psi(k+1) = psi + (psi_c - psi) tau /
          beta_psi`` do not involve x, y, z: ``dv_max``, ``dpsi_max`` and the speed and yaw
          bounds are unchanged (an x or y error has no effect on any Table 5 quantity);
        * ``lambda(k+1) = lambda + (z_c - z) tau / beta_z - lambda tau / beta_lambda``: with
          the box computed at ``z^ = z + e_z`` the true vertical rate is
          ``(lambda(k+1) - lambda) / tau = (z_c - z^) / beta_z - lambda / beta_lambda +
          e_z / beta_z`` and the true ``lambda(k+1)`` is the planned one plus
          ``e_z tau / beta_z``.

        With ``|e_z| <= E = position_error_m`` the limits that keep Table 5 on the true state
        for any admissible command of the tightened box are therefore exactly::

            dlambda_max' = dlambda_max - E / beta_z
            lambda_max'  = lambda_max  - E tau / beta_z
            lambda_min'  = lambda_min  + E tau / beta_z

        (paper values, E = 0.8 m, tau = 0.5 s: 3.2 m/s^2 and +-4.6 m/s).

        Parameters
        ----------
        position_error_m
            Bound E (m, >= 0) on the measurement error of each position axis.
        dt
            Sample period tau (s).

        Returns
        -------
        SemiDecoupledModel
            ``dataclasses.replace`` of this model with the three limits above.

        Raises
        ------
        ConfigurationError
            If the error leaves no admissible vertical rate or speed
            (``dlambda_max' <= 0`` or ``lambda_min' >= lambda_max'``).
        """
        e = float(position_error_m)
        if not (math.isfinite(e) and e >= 0):
            raise ConfigurationError(f"must be a finite number >= 0, got {e!r}", "position_error")
        if e == 0:
            return self
        dl = self.dlambda_max - e / self.beta_z
        shrink = e * float(dt) / self.beta_z
        lo, hi = self.lambda_min + shrink, self.lambda_max - shrink
        if not (dl > 0 and lo < hi):
            raise ConfigurationError(
                f"a position error of {e:g} m leaves no admissible vertical rate (eq. 3: "
                f"dlambda_max - E / beta_z = {dl:g} m/s^2, lambda in [{lo:g}, {hi:g}] m/s)",
                "position_noise_m",
            )
        return dataclasses.replace(self, dlambda_max=dl, lambda_min=lo, lambda_max=hi)

    def velocity_change_bounds(self) -> tuple[float, float]:
        """Bounds on how fast and how far the velocity vector of eq. 3 can change (Table 5).

        The position moves by ``tau w(k)`` per sample with ``w = (v sin psi, v cos psi,
        lambda)``. Under the rate limits of eq. 5, between two samples
        ``|v1 e(psi1) - v0 e(psi0)|^2 = (v1 - v0)^2 + 2 v0 v1 (1 - cos(psi1 - psi0))
        <= (dv_max tau)^2 + (v_max dpsi_max tau)^2`` (``1 - cos x <= x^2 / 2``) and
        ``|lambda1 - lambda0| <= dlambda_max tau``.

        Returns
        -------
        a_max : float
            ``hypot(dv_max, v_max dpsi_max, dlambda_max)`` (m/s^2): ``|w(k+1) - w(k)| <=
            a_max tau`` (paper: 6.23 m/s^2).
        c_max : float
            ``hypot(2 v_max, lambda_max - lambda_min)`` (m/s): the largest difference of two
            admissible velocity vectors (paper: 31.6 m/s).
        """
        a_h = math.hypot(self.dv_max, self.v_max * self.dpsi_max)
        return (
            math.hypot(a_h, self.dlambda_max),
            math.hypot(2.0 * self.v_max, self.lambda_max - self.lambda_min),
        )

    def measured_position_drift(self, dt: float, n: int) -> float:
        """Gain of a z measurement error on a constant-velocity prediction ``n`` samples on.

        A UAV that planned at sample m from ``z^ = z + e`` and applied its first command
        is, at m + 1, at the planned z minus e (``z(k+1) = z + lambda tau`` does not involve
        the command) with ``lambda(m+1)`` larger than planned by ``e tau / beta_z`` (eq. 3).
        Continued at its velocity of m + 1, its z at m + n is off the planned continuation
        by ``-e (1 - (n - 1) tau^2 / beta_z)``; x and y are off by exactly ``-e_x``,
        ``-e_y`` (eq. 3 moves them with v and psi only).

        Parameters
        ----------
        dt
            Sample period tau (s).
        n
            Samples after the planning sample (>= 1).

        Returns
        -------
        float
            ``|1 - (n - 1) tau^2 / beta_z|`` (dimensionless).
        """
        return abs(1.0 - (int(n) - 1) * float(dt) ** 2 / self.beta_z)

    # --- the seam (protocols.MotionModel): what the framework reads of a state -------------

    def kinematics(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position ``(x, y, z)`` (m) and velocity ``(v sin psi, v cos psi, lambda)`` (m/s)
        of states (..., 6), each (..., 3): the displacement per sample of eq. 3 over tau."""
        X = np.asarray(X, dtype=float)
        pos = X[..., [0, 1, 4]]
        vel = np.stack(
            [X[..., 2] * np.sin(X[..., 3]), X[..., 2] * np.cos(X[..., 3]), X[..., 5]], axis=-1
        )
        return pos, vel

    def kinematic_state(self, x: np.ndarray) -> np.ndarray:
        """The state itself: the obstacles' layout ``[x, y, v, psi, z, lambda]`` is eq. 3's
        (psi unwrapped, as the state carries it)."""
        return np.array(x, dtype=float)

    def state_from_kinematics(
        self, position: np.ndarray, speed: float, heading: float, climb_rate: float
    ) -> np.ndarray:
        """``[x, y, v, psi, z, lambda]`` (section 2.2) from a position, speed, heading and
        climb rate."""
        p = np.asarray(position, dtype=float)
        return np.array([p[0], p[1], speed, heading, p[2], climb_rate], dtype=float)

    def speed_bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Table 5's horizontal ``(v_min, v_max)`` and vertical ``(lambda_min, lambda_max)``
        speed ranges (m/s)."""
        return (self.v_min, self.v_max), (self.lambda_min, self.lambda_max)

    def rate_limits(self) -> tuple[float, float, float]:
        """Table 5's rate limits ``(dv_max, dpsi_max, dlambda_max)`` (m/s^2, rad/s, m/s^2)."""
        return self.dv_max, self.dpsi_max, self.dlambda_max

    def max_speed(self) -> float:
        """``hypot(v_max, max |lambda|)`` (m/s, Table 5: 15.8): eq. 3 moves the position by
        ``tau (v sin psi, v cos psi, lambda)`` per sample."""
        return float(np.hypot(self.v_max, max(abs(self.lambda_min), abs(self.lambda_max))))

    def brake_control(self, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt: float) -> np.ndarray:
        """Slowest admissible speed, current yaw, level off.

        The speed command at the bottom of eq. 5's box, the yaw command of
        :meth:`hold_control` (clipped into the box), and the altitude command of the box that
        brings the vertical motion of the following sample closest to zero (the vertical
        response of eq. 3 is affine in it: the root of the affine displacement, clipped).
        """
        x = np.asarray(x, dtype=float)
        u = np.clip(self.hold_control(x), lo, hi)
        u[0] = lo[0]

        def climb(zc: float) -> float:
            x1 = self.step_batch(x, np.array([u[0], u[1], zc]), dt)
            return float(self.step_batch(x1, self.hold_control(x1), dt)[4] - x1[4])

        d_lo, d_hi = climb(lo[2]), climb(hi[2])
        if np.isfinite(d_lo) and np.isfinite(d_hi) and d_lo != d_hi:
            u[2] = lo[2] + np.clip(d_lo / (d_lo - d_hi), 0.0, 1.0) * (hi[2] - lo[2])
        return u

    def state_limit_violations(
        self, states: np.ndarray, controls: np.ndarray, dt: float, tol: float
    ) -> dict[str, int]:
        """Samples outside the Table 5 bounds and rate limits (eq. 5, forward differences of
        the states over tau); yaw bounds only when enforced. ``controls`` is not read."""
        v, psi, lam = states[..., 2], states[..., 3], states[..., 5]
        rv = np.diff(v, axis=0) / dt
        rpsi = np.diff(psi, axis=0) / dt
        rl = np.diff(lam, axis=0) / dt
        out = {
            "v_bounds": int(np.sum((v < self.v_min - tol) | (v > self.v_max + tol))),
            "lambda_bounds": int(
                np.sum((lam < self.lambda_min - tol) | (lam > self.lambda_max + tol))
            ),
            "dv_rate": int(np.sum(np.abs(rv) > self.dv_max + tol)),
            "dpsi_rate": int(np.sum(np.abs(rpsi) > self.dpsi_max + tol)),
            "dlambda_rate": int(np.sum(np.abs(rl) > self.dlambda_max + tol)),
        }
        if self.enforce_yaw_bounds:
            out["psi_bounds"] = int(np.sum((psi < self.psi_min - tol) | (psi > self.psi_max + tol)))
        out["total"] = int(sum(out.values()))
        return out

    def hold_control(self, x: np.ndarray) -> np.ndarray:
        """Hold speed, yaw and altitude: ``[v, psi, z + beta_z lambda / beta_lambda]``.

        The altitude command is the one that keeps lambda constant (lambda(k+1) = lambda when
        z_c = z + beta_z lambda / beta_lambda); with lambda = 0 it holds the altitude.
        """
        x = np.asarray(x, dtype=float)
        return np.array([x[2], x[3], x[4] + self.beta_z * x[5] / self.beta_lambda])

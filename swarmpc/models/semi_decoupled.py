"""The semi-decoupled 6-state UAV model of the paper (eq. 3, eq. 5, Tables 5 and 7).

State ``X = [x, y, v, psi, z, lambda]`` (m, m, m/s, rad, m, m/s), the paper's order (section
2.2); control ``U = [v_c, psi_c, z_c]`` (m/s, rad, m). Yaw is measured from +Y towards +X and
is not wrapped (READING.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.mathops import cos, fmax, fmin, select, sin, specialise  # noqa: F401  (re-bound by specialise)
from swarmpc.framework.protocols import MotionModel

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
        READING.md: the paper lets psi go negative (unwrapped); default False.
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
        from swarmpc.framework.errors import ConfigurationError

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
        from swarmpc.obstacles._common import check_keys, number

        check_keys(table, set(_CONFIG_KEYS) | {"kind", "enforce_yaw_bounds"}, path)
        kwargs: dict[str, Any] = {}
        for key, (field, scale) in _CONFIG_KEYS.items():
            if key in table:
                kwargs[field] = number(table, key, path) * scale
        if "enforce_yaw_bounds" in table:
            v = table["enforce_yaw_bounds"]
            if not isinstance(v, bool):
                from swarmpc.framework.errors import ConfigurationError

                raise ConfigurationError(
                    f"must be true or false, got {v!r}", f"{path}.enforce_yaw_bounds"
                )
            kwargs["enforce_yaw_bounds"] = v
        try:
            return cls(**kwargs)
        except Exception as exc:  # re-raise with the scenario path
            from swarmpc.framework.errors import ConfigurationError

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
        """Eq. 3: one sample of the semi-decoupled model (lambda update uses z(k), READING)."""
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
        """State-dependent admissible control box (READING.md, constraints of eq. 5).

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

    def hold_control(self, x: np.ndarray) -> np.ndarray:
        """Hold speed, yaw and altitude: ``[v, psi, z + beta_z lambda / beta_lambda]``.

        The altitude command is the one that keeps lambda constant (lambda(k+1) = lambda when
        z_c = z + beta_z lambda / beta_lambda); with lambda = 0 it holds the altitude.
        """
        x = np.asarray(x, dtype=float)
        return np.array([x[2], x[3], x[4] + self.beta_z * x[5] / self.beta_lambda])

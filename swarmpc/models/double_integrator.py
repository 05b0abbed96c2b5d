"""A point-mass (double-integrator) UAV model: position and velocity states, acceleration
controls, as the swarm MPC literature writes a multirotor.

State ``X = [x, y, z, vx, vy, vz]`` (m, m, m, m/s, m/s, m/s), control ``U = [ax, ay, az]``
(m/s^2), world frame. The step is the forward-Euler discretisation of ``p'' = a``::

    p(k+1) = p(k) + tau v(k),    v(k+1) = v(k) + tau a(k).

The position advances with the velocity of sample k held over the step, as eq. 3 advances it,
so the flight between two samples is exactly the straight segment p(k) -> p(k+1) that the
planner's continuous clearance rows and ``swarmpc verify`` check (a zero-order-hold
discretisation, ``p(k+1) = p(k) + tau v + tau^2 a / 2``, would bend the path between samples
up to ``tau^2 |a| / 8`` = 0.22 m off that segment at the default bounds). As in eq. 3, the
control of sample k first moves the position at k + 2.

It is not the paper's model (eq. 3): it exists so that the framework's motion-model seam is
exercised by a second model with a different state layout, no yaw and no minimum speed. The
safety continuation beyond N_p holds the plan's last control, as eq. 9 does from N_m to N_p
(the default :meth:`~swarmpc.framework.core.protocols.MotionModel.continuation`), so the velocity
bounds make every certified plan end on a coast or a bounded acceleration.

The acceleration bounds are constraint rows as well as the control box. The population
solvers place every control inside the box by construction; a solver that plans in physical
units (IPOPT) only sees the rows, so without them it returned accelerations beyond the box,
the controller clipped the applied control into it, and the UAV left the path that was
certified: ``swarmpc run paper_double_integrator --solver ipopt`` went 1.07 m into mountain
area 2 with 11 uncertified steps; with the rows it is certified, with no uncertified step
(README, "Noticed and left alone"). The contract check of a motion model tests that a control
just outside the box breaks a row (:func:`swarmpc.framework.plugins.contracts.check_model`).

The cost keeps eqs. 10-11 without the yaw term (no yaw state); the controls enter the cost as eqs.
10-11's R terms: ax, ay in the xy cost with R^xy, az in the z cost with R^z.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.mathops import fmax, fmin  # noqa: F401  (re-bound by specialise)
from swarmpc.framework.core.protocols import MotionModel
from swarmpc.framework.core.schema import check_keys, number

#: scenario key -> dataclass field (SI units)
_CONFIG_KEYS: dict[str, str] = {
    "v_max_mps": "v_max",
    "vz_max_mps": "vz_max",
    "a_max_mps2": "a_max",
    "az_max_mps2": "az_max",
}

# indices into the model parameter vector mp (see DoubleIntegratorModel.parameter_vector)
_TAU, _VMAX, _VZMAX, _AMAX, _AZMAX = 0, 1, 2, 3, 4


@dataclasses.dataclass(frozen=True, kw_only=True)
class DoubleIntegratorModel(MotionModel):
    """Point mass with bounded acceleration and speed.

    Parameters
    ----------
    v_max
        Bound of each horizontal velocity component, ``|vx|, |vy| <= v_max`` (m/s; default
        15, the paper's v_max of Table 5; the horizontal speed is then at most sqrt(2)
        v_max). Per-axis velocity and acceleration bounds keep the admissible control set a
        box that holds the velocity bounds by construction, as eq. 5's box does for eq. 3.
    vz_max
        Vertical speed bound ``|vz| <= vz_max`` (m/s; default 5, Table 5's lambda bounds).
    a_max
        Horizontal acceleration bound per axis, ``|ax|, |ay| <= a_max`` (m/s^2; default 4,
        Table 5's dv_max).
    az_max
        Vertical acceleration bound ``|az| <= az_max`` (m/s^2; default 4, Table 5's
        dlambda_max).
    """

    name: ClassVar[str] = "double_integrator"
    state_names: ClassVar[tuple[str, ...]] = ("x", "y", "z", "vx", "vy", "vz")
    control_names: ClassVar[tuple[str, ...]] = ("ax_cmd", "ay_cmd", "az_cmd")
    position_indices: ClassVar[tuple[int, int, int]] = (0, 1, 2)
    velocity_indices: ClassVar[tuple[int, int, int] | None] = (3, 4, 5)
    yaw_index: ClassVar[int | None] = None
    #: the position at k + 1 is fixed by the state at k (forward Euler, like eq. 3)
    position_delay_steps: ClassVar[int] = 1
    n_constraint_rows: ClassVar[int] = 12
    constraint_row_names: ClassVar[tuple[str, ...]] = (
        "vx <= v_max",
        "-vx <= v_max",
        "vy <= v_max",
        "-vy <= v_max",
        "vz <= vz_max",
        "-vz <= vz_max",
        "ax <= a_max",
        "-ax <= a_max",
        "ay <= a_max",
        "-ay <= a_max",
        "az <= az_max",
        "-az <= az_max",
    )
    #: which cost each control enters (eqs. 21-22): ax, ay the xy cost, az the z cost
    control_parts: ClassVar[tuple[int, ...]] = (0, 0, 1)

    v_max: float = 15.0
    vz_max: float = 5.0
    a_max: float = 4.0
    az_max: float = 4.0

    def __post_init__(self) -> None:
        for key, f in _CONFIG_KEYS.items():
            v = getattr(self, f)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigurationError(f"must be a positive finite number, got {v!r}", key)

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str = "model") -> DoubleIntegratorModel:
        """Build from the ``[model]`` table (``kind = "double_integrator"`` plus the keys of
        :data:`_CONFIG_KEYS`, each optional, > 0)."""
        check_keys(table, {"kind", *_CONFIG_KEYS}, path)
        kwargs = {
            f: number(table, key, path, positive=True)
            for key, f in _CONFIG_KEYS.items()
            if key in table
        }
        return cls(**kwargs)

    def to_config(self) -> dict[str, Any]:
        """The ``[model]`` table that :meth:`from_config` reads back unchanged."""
        return {"kind": self.name, **{k: float(getattr(self, f)) for k, f in _CONFIG_KEYS.items()}}

    @classmethod
    def example_state(cls) -> np.ndarray:
        """A state inside every bound (contract tests): 10 m up, flying 10 m/s along +Y."""
        return np.array([0.0, 0.0, 10.0, 0.0, 10.0, 0.0])

    def parameter_vector(self, dt: float) -> np.ndarray:
        """``mp`` = [tau, v_max, vz_max, a_max, az_max]."""
        return np.array([dt, self.v_max, self.vz_max, self.a_max, self.az_max], dtype=float)

    @staticmethod
    def step(x, u, mp):
        """Forward Euler of ``p'' = a`` over tau (module docstring)."""
        tau = mp[0]
        return (
            x[0] + tau * x[3],
            x[1] + tau * x[4],
            x[2] + tau * x[5],
            x[3] + tau * u[0],
            x[4] + tau * u[1],
            x[5] + tau * u[2],
        )

    @staticmethod
    def constraint_rows(x, xn, u, mp):
        """``g <= 0`` of one step: the velocity bounds per axis at the state reached (m/s),
        then the acceleration bounds per axis of the control applied (m/s^2). Together they
        are the control box (:meth:`control_box`), which the population solvers keep by
        construction; as rows they bind a solver that plans in physical units (module
        docstring)."""
        return (
            xn[3] - mp[1],
            -xn[3] - mp[1],
            xn[4] - mp[1],
            -xn[4] - mp[1],
            xn[5] - mp[2],
            -xn[5] - mp[2],
            u[0] - mp[3],
            -u[0] - mp[3],
            u[1] - mp[3],
            -u[1] - mp[3],
            u[2] - mp[4],
            -u[2] - mp[4],
        )

    @staticmethod
    def control_box(x, mp):
        """Per axis ``[-a_max, a_max]`` (``az_max`` vertically), narrowed so that the velocity
        after one step stays within ``+/- v_max`` (``+/- vz_max`` vertically)."""
        tau = mp[0]
        return (
            fmin(fmax(-mp[3], (-mp[1] - x[3]) / tau), mp[3]),
            fmax(fmin(mp[3], (mp[1] - x[3]) / tau), -mp[3]),
            fmin(fmax(-mp[3], (-mp[1] - x[4]) / tau), mp[3]),
            fmax(fmin(mp[3], (mp[1] - x[4]) / tau), -mp[3]),
            fmin(fmax(-mp[4], (-mp[2] - x[5]) / tau), mp[4]),
            fmax(fmin(mp[4], (mp[2] - x[5]) / tau), -mp[4]),
        )

    def hold_control(self, x: np.ndarray) -> np.ndarray:
        """Zero acceleration: hold the velocity."""
        return np.zeros(3)

    # --- the seam (protocols.MotionModel) -----------------------------------------------

    def speed_bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Horizontal ``(0, v_max)`` and vertical ``(-vz_max, vz_max)`` speed ranges (m/s) of
        an initial state (a horizontal speed up to ``v_max`` has components within the
        per-axis bounds along any heading)."""
        return (0.0, self.v_max), (-self.vz_max, self.vz_max)

    def max_speed(self) -> float:
        """``hypot(v_max, v_max, vz_max)`` (m/s): the per-axis bounds' corner."""
        return float(np.sqrt(2.0 * self.v_max**2 + self.vz_max**2))

    def brake_control(self, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt: float) -> np.ndarray:
        """Decelerate towards rest: ``-v / tau`` per axis, clipped into the box."""
        x = np.asarray(x, dtype=float)
        return np.clip(-x[3:6] / dt, lo, hi)

    def velocity_change_bounds(self) -> tuple[float, float]:
        """Bounds on how fast and how far the velocity can change (the margins of stale and
        synchronous plans, :mod:`swarmpc.framework.mission.faults`).

        Returns
        -------
        a_max : float
            ``hypot(sqrt(2) a_max, az_max)`` (m/s^2): ``|v(k+1) - v(k)| = tau |a| <= a_max
            tau`` with the per-axis acceleration box.
        c_max : float
            ``hypot(2 v_max, 2 vz_max)`` (m/s): the largest difference of two admissible
            velocities.
        """
        return (
            math.hypot(math.sqrt(2.0) * self.a_max, self.az_max),
            2.0 * math.sqrt(2.0 * self.v_max**2 + self.vz_max**2),
        )

"""Plugin contracts: motion models, obstacles and solvers.

A plugin is a class registered under a name (see :mod:`swarmpc.framework.core.registry`). The three
bases below state what the framework calls; :mod:`swarmpc.framework.plugins.contracts` checks a
plugin against them.
"""

from __future__ import annotations

import abc
import copy
import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from swarmpc.framework.core.mathops import specialise


class MotionModel(abc.ABC):
    """A discrete-time motion model written once over :mod:`swarmpc.framework.core.mathops`.

    The scalar functions ``step``, ``constraint_rows`` and ``control_box`` are static methods
    written over the math vocabulary; the framework specialises them to numpy (batched), numba
    (population solvers) and CasADi (IPOPT). The model's parameters travel as one float vector
    (:meth:`parameter_vector`) so that the compiled and symbolic problems need no rebuild when a
    parameter changes.

    Class attributes
    ----------------
    state_names, control_names
        Names of the state and control components, in vector order.
    position_indices
        Indices of x, y, z (m) in the state.
    yaw_index
        Index of the yaw angle psi (rad) in the state, or None for a model without one (the
        cost then has no yaw-tracking term, eq. 10's e_psi).
    velocity_indices
        Indices of the world-frame velocity (vx, vy, vz) (m/s) in the state, or None when
        the velocity is not a state (then :meth:`kinematics` must be overridden).
    position_delay_steps
        Number of steps after which a control first moves the position (1 for eq. 3: x(k+1)
        depends on the state at k only). Clearance rows at earlier predicted steps are not
        constraints (nothing can change them).
    n_constraint_rows
        Length of the tuple returned by :meth:`constraint_rows`.

    Everything the framework outside the problem kernel knows of a state goes through the
    hooks below (:meth:`kinematics`, :meth:`kinematic_state`, :meth:`state_from_kinematics`,
    :meth:`max_speed`, :meth:`brake_control`, :meth:`state_limit_violations`): obstacles,
    results, metrics, the generator, culling and the fallback chain never index a state.
    """

    name: ClassVar[str] = ""
    state_names: ClassVar[tuple[str, ...]] = ()
    control_names: ClassVar[tuple[str, ...]] = ()
    position_indices: ClassVar[tuple[int, int, int]] = (0, 1, 2)
    velocity_indices: ClassVar[tuple[int, int, int] | None] = None
    yaw_index: ClassVar[int | None] = 3
    position_delay_steps: ClassVar[int] = 1
    n_constraint_rows: ClassVar[int] = 0
    constraint_row_names: ClassVar[tuple[str, ...]] = ()

    @property
    def n_x(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def n_u(self) -> int:
        """Number of controls."""
        return len(self.control_names)

    @abc.abstractmethod
    def parameter_vector(self, dt: float) -> np.ndarray:
        """Model parameters as the float vector ``mp`` the scalar functions read, shape (n_mp,)."""

    @staticmethod
    @abc.abstractmethod
    def step(x, u, mp):
        """Next state as a tuple of ``n_x`` scalars from state ``x`` (n_x,) and control ``u``."""

    @staticmethod
    @abc.abstractmethod
    def constraint_rows(x, xn, u, mp):
        """Constraint rows ``g <= 0`` of one step from ``x`` to ``xn`` under ``u`` (tuple)."""

    @staticmethod
    @abc.abstractmethod
    def control_box(x, mp):
        """Admissible control box at state ``x``: tuple ``(lo_0, hi_0, lo_1, hi_1, ...)``."""

    @staticmethod
    def continuation(x, u_last, x_last, mp):
        """Control of the safety continuation at state ``x`` (mathops; docs/safety.md).

        Beyond the prediction horizon N_p the hard rows follow the plan up to the safety
        horizon N_s with this control; ``u_last`` is the plan's last control, ``x_last`` the
        state it was applied at (step N_p - 1). Default: ``u_last`` held (eq. 9's rule).
        """
        return u_last

    @abc.abstractmethod
    def hold_control(self, x: np.ndarray) -> np.ndarray:
        """A control that holds the current state as closely as possible, shape (n_u,)."""

    @classmethod
    def example_state(cls) -> np.ndarray:
        """A state (n_x,) inside every bound of the model (contract checks, examples).

        Required: the default raises NotImplementedError, which the contract check reports.
        """
        raise NotImplementedError(f"{cls.__name__} does not define example_state()")

    # --- the seam: what the framework reads of a state ------------------------------------

    def kinematics(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (m) and world-frame velocity (m/s) of states (..., n_x), each (..., 3).

        Default: the state components at :attr:`position_indices` and
        :attr:`velocity_indices`; a model whose velocity is not a state overrides this.
        """
        X = np.asarray(X, dtype=float)
        pos = X[..., list(self.position_indices)]
        if self.velocity_indices is None:
            raise NotImplementedError(
                f"motion model {self.name or type(self).__name__!r} has no velocity_indices: "
                "override kinematics(X) to return (position, velocity)"
            )
        return pos, X[..., list(self.velocity_indices)]

    def kinematic_state(self, x: np.ndarray) -> np.ndarray:
        """The state as obstacles read it: ``[x, y, v_h, psi, z, v_z]`` (m, m, m/s, rad, m,
        m/s), shape (6,): position, horizontal speed, heading of the horizontal velocity
        (from +Y towards +X, the convention of eq. 3) and vertical speed.

        Obstacle activations (eqs. 12-18) are written on this layout, whatever the model; it
        is the state layout of the paper's model (section 2.2). The heading of a UAV at
        rest horizontally is the state's yaw (:attr:`yaw_index`).
        """
        x = np.asarray(x, dtype=float)
        p, w = self.kinematics(x)
        vh = float(np.hypot(w[0], w[1]))
        if vh > 0.0:
            psi = float(np.arctan2(w[0], w[1]))
        else:
            psi = 0.0 if self.yaw_index is None else float(x[self.yaw_index])
        return np.array([p[0], p[1], vh, psi, p[2], w[2]], dtype=float)

    def state_from_kinematics(
        self, position: np.ndarray, speed: float, heading: float, climb_rate: float
    ) -> np.ndarray:
        """A state (n_x,) at ``position`` (3,) (m) flying at horizontal ``speed`` (m/s) along
        ``heading`` (rad, from +Y towards +X) and climbing at ``climb_rate`` (m/s): how a
        scenario's ``[[uavs]]`` entry (x_m, y_m, z_m, v_mps, psi_deg, lambda_mps) becomes a
        state. The inverse of :meth:`kinematic_state`.

        Default: the position and velocity components (:attr:`velocity_indices`) set, the
        yaw set to ``heading``, every other component 0.
        """
        if self.velocity_indices is None:
            raise NotImplementedError(
                f"motion model {self.name or type(self).__name__!r} has no velocity_indices: "
                "override state_from_kinematics(position, speed, heading, climb_rate)"
            )
        x = np.zeros(self.n_x)
        x[list(self.position_indices)] = np.asarray(position, dtype=float)
        w = (speed * np.sin(heading), speed * np.cos(heading), climb_rate)
        x[list(self.velocity_indices)] = w
        if self.yaw_index is not None and self.yaw_index not in (
            *self.position_indices,
            *self.velocity_indices,
        ):
            x[self.yaw_index] = heading
        return x

    def speed_bounds(
        self,
    ) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
        """Admissible horizontal and vertical speed ranges (m/s) of a state, each
        ``(lo, hi)`` or None when the model has no such bound; a scenario's initial
        ``v_mps`` / ``lambda_mps`` are checked against them. Default: ``(None, None)``."""
        return None, None

    def rate_limits(self) -> tuple[float | None, float | None, float | None]:
        """Bounds on the rates of the horizontal speed (m/s^2), the heading (rad/s) and the
        vertical speed (m/s^2) of :meth:`kinematic_state`, each None when the model has no
        such limit; drawn by the rate figures. Default: ``(None, None, None)``."""
        return None, None, None

    def max_speed(self) -> float:
        """Upper bound (m/s) of the speed ``|velocity|`` over every admissible state.

        The framework culls obstacles and neighbours that cannot be reached within the
        safety horizon at this speed (:func:`swarmpc.framework.control.uav_controller.
        max_step_displacement`). Default: infinity, which culls nothing (always sound).
        """
        return math.inf

    def brake_control(self, x: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt: float) -> np.ndarray:
        """The last-resort control of the fallback chain at state ``x`` (n_x,): the command
        that slows the UAV the most within the admissible box ``[lo, hi]`` (n_u,) each.

        Default: :meth:`hold_control` clipped into the box.
        """
        return np.clip(self.hold_control(x), lo, hi)

    # --- optional: the margins of faulty links (swarmpc.framework.mission.faults) ---------

    def velocity_change_bounds(self) -> tuple[float, float] | None:
        """``(a_max, c_max)``: how fast (m/s^2) and how far (m/s) the world-frame velocity
        can change, the bounds from which a stale or extrapolated plan's margin is computed.
        Default None: the model does not say, and a channel with stale plans needs
        ``faults.stale_margin = "none"``."""
        return None

    def tightened(self, position_error_m: float, dt: float) -> MotionModel | None:
        """The model whose limits, met on a state measured with a position error up to
        ``position_error_m`` (m), still hold on the true state (Table 5 on the true state under
        noise). Default None: the model cannot, and position noise is refused."""
        return None

    def measured_position_drift(self, dt: float, n: int) -> float | None:
        """How much a position error of 1 m in the measured state can grow over ``n`` steps
        of ``dt`` (s) of the plan made from it (the factor of the noise margin). Default None:
        the model does not say, and position noise is refused."""
        return None

    def state_limit_violations(
        self, states: np.ndarray, controls: np.ndarray, dt: float, tol: float
    ) -> dict[str, int]:
        """Count violated limits of a flown trajectory: states (K + 1, n_uav, n_x), applied
        controls (K, n_uav, n_u). Returns counts by name and ``"total"``.

        Default: per row of :meth:`constraint_rows` over the flown transitions, the number of
        transitions where the row exceeds ``tol``. The paper's model counts Table 5's bounds
        and rate limits on the states instead (the figures of the paper).
        """
        out: dict[str, int] = {}
        if len(controls):
            g = self.step_rows(states[:-1], states[1:], controls, dt)  # (K, n, rows)
            names = tuple(self.constraint_row_names) or tuple(
                f"row {q}" for q in range(g.shape[-1])
            )
            for q, name in enumerate(names):
                out[name] = int(np.sum(g[..., q] > tol))
        out["total"] = int(sum(out.values()))
        return out

    # --- numpy conveniences (batched over any leading dimensions) -------------------------

    def step_batch(self, X: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
        """Model step on states (..., n_x) and controls (..., n_u), broadcast: (..., n_x)."""
        X = np.asarray(X, dtype=float)
        U = np.asarray(U, dtype=float)

        f = specialise(type(self).step, "numpy")
        if X.ndim == 1 and U.ndim == 1:  # one state: the same scalar arithmetic, no broadcast
            return np.array(f(X, U, self.parameter_vector(dt)), dtype=float)
        out = f(np.moveaxis(X, -1, 0), np.moveaxis(U, -1, 0), self.parameter_vector(dt))
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def admissible_box(self, X: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Admissible control box at states (..., n_x): ``(lo, hi)``, each (..., n_u)."""
        X = np.asarray(X, dtype=float)

        f = specialise(type(self).control_box, "numpy")
        if X.ndim == 1:  # one state: the same scalar arithmetic, no broadcast
            box = np.array(f(X, self.parameter_vector(dt)), dtype=float)
            return box[0::2].copy(), box[1::2].copy()
        b = np.broadcast_arrays(*f(np.moveaxis(X, -1, 0), self.parameter_vector(dt)))
        return np.stack(b[0::2], axis=-1), np.stack(b[1::2], axis=-1)

    def step_rows(self, X: np.ndarray, Xn: np.ndarray, U: np.ndarray, dt: float) -> np.ndarray:
        """Constraint rows ``g <= 0`` of transitions (..., n_x) -> (..., n_x) under (..., n_u)."""
        f = specialise(type(self).constraint_rows, "numpy")
        rows = f(
            np.moveaxis(np.asarray(X, float), -1, 0),
            np.moveaxis(np.asarray(Xn, float), -1, 0),
            np.moveaxis(np.asarray(U, float), -1, 0),
            self.parameter_vector(dt),
        )
        return np.stack(np.broadcast_arrays(*rows), axis=-1)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Activation:
    """What an obstacle contributes to one UAV's MPC problem at time k.

    Decided numerically from the state at time k only (terms are switched from the state at
    k, not inside the prediction; docs/paper_reading.md, eqs. 12-18) and passed to the problem
    as parameters.

    Attributes
    ----------
    within_detection
        Surface distance to the obstacle is at most the detection distance d^d (m).
    ray_distance
        Perpendicular distance (m) from the obstacle centre / axis to the velocity ray
        (d^ss, d^cs or d^hs of eqs. 13, 14, 18).
    xy_term
        ``(cx, cy, R_xy)`` of an active horizontal barrier term (eqs. 12, 14, 17), else None.
    z_term
        ``(z_target, weight)`` of an active altitude term (eqs. 13, 15, 18), else None.
    mode
        Free text for the step record: ``"off"``, ``"bypass"``, ``"leap"``, ``"avoid"``,
        ``"above"``, ``"below"``; a wall's ``"opening"`` (the ray passes an opening that
        admits the UAV: no leap or bypass term) and, in a group of touching obstacles
        (:mod:`swarmpc.obstacles.groups`), ``"group"`` (the group's one term is carried by
        another member).
    """

    within_detection: bool
    ray_distance: float
    xy_term: tuple[float, float, float] | None = None
    z_term: tuple[float, float] | None = None
    mode: str = "off"

    @property
    def detected(self) -> bool:
        """An avoidance term is on: the obstacle counts as detected for eq. 23."""
        return self.xy_term is not None or self.z_term is not None


class Obstacle(abc.ABC):
    """An obstacle primitive.

    Subclasses are frozen dataclasses of their geometric parameters. ``sdf`` is a static
    method written over :mod:`swarmpc.framework.core.mathops` reading the float row returned by
    :meth:`parameter_row` (width :data:`PARAM_WIDTH`); it is the one geometry used by the
    cost, the hard clearance constraint and the reported clearance of every solver.

    Class attributes
    ----------------
    kind
        Registered name (``"sphere"``).
    threat_rank
        Priority rule 1 of section 3.3: higher ranks first (sphere 3 > hemisphere 2 >
        cylinder 1). Plugins choose their own rank.
    PARAM_WIDTH
        Width of every obstacle's parameter row (floats), the same for all kinds (the
        clearance rows of one problem share one parameter array): 24, what a wall with four
        openings needs (:mod:`swarmpc.obstacles.wall`). Kinds with fewer parameters pad
        their row with zeros (:meth:`padded_row`).
    convex
        The solid is a convex set, so its signed distance is a convex function along any
        line (``swarmpc verify`` then also uses secant bounds between sub-samples). False
        unless a kind declares it: the safe default for a plugin. An instance attribute
        (property) is allowed where convexity depends on the parameters (a wall with
        openings is not convex, one without is).
    """

    kind: ClassVar[str] = ""
    threat_rank: ClassVar[int] = 0
    PARAM_WIDTH: ClassVar[int] = 24
    convex: ClassVar[bool] = False

    name: str

    @classmethod
    def example_config(cls) -> dict[str, Any]:
        """A scenario table that :meth:`from_config` accepts (contract checks, examples).

        Required by the contract check unless it is given a table: the default raises
        NotImplementedError, which the check reports as a missing hook.
        """
        raise NotImplementedError(f"{cls.__name__} does not define example_config()")

    @classmethod
    @abc.abstractmethod
    def from_config(cls, table: Mapping[str, Any], path: str) -> Obstacle:
        """Build from a scenario table; raise ConfigurationError naming ``path`` on bad input."""

    @abc.abstractmethod
    def to_config(self) -> dict[str, Any]:
        """The scenario table that :meth:`from_config` reads back unchanged."""

    @abc.abstractmethod
    def parameter_row(self) -> np.ndarray:
        """Geometric parameters as a float vector of width PARAM_WIDTH."""

    @classmethod
    def padded_row(cls, values: Any) -> np.ndarray:
        """A parameter row: ``values`` (at most PARAM_WIDTH floats) followed by zeros,
        shape (PARAM_WIDTH,)."""
        v = np.asarray(values, dtype=float).reshape(-1)
        if len(v) > cls.PARAM_WIDTH:
            raise ValueError(f"at most {cls.PARAM_WIDTH} parameters, got {len(v)}")
        row = np.zeros(cls.PARAM_WIDTH)
        row[: len(v)] = v
        return row

    @staticmethod
    @abc.abstractmethod
    def sdf(px, py, pz, prm):
        """Signed distance (m) from the point to the surface; negative inside."""

    @abc.abstractmethod
    def activation(self, state: np.ndarray, settings: Any) -> Activation:
        """Activation geometry at time k for a UAV in ``state``: its kinematic state
        ``[x, y, v_h, psi, z, v_z]`` (6,) (:meth:`MotionModel.kinematic_state`, the same
        layout for every motion model)."""

    @abc.abstractmethod
    def fcl_geometry(self) -> Any:
        """The solid as ``fcl`` collision geometry: one piece or a list of pieces.

        A piece is ``(geometry, translation)`` or ``(geometry, rotation, translation)``:
        an ``fcl`` geometry, its rotation (3, 3) (default identity) and translation (3,)
        (m) in the world frame. Several pieces are their union (a wall's solid parts
        around its openings); :mod:`swarmpc.obstacles.fcl_geometry` measures distances
        to the union.
        """

    def fcl_base(self) -> tuple[float, Any] | None:
        """For a solid that is :meth:`fcl_geometry` cut by a horizontal plane (FCL has no
        such primitive, e.g. a half-ball): ``(z_b, piece)``, the solid being the pieces at
        z >= z_b (m), and ``piece`` (as in :meth:`fcl_geometry`) an FCL solid whose nearest
        point to any point below the plane is the solid's nearest point (a hemisphere: a
        cylinder standing on its base disk). The exact FCL checks
        (:mod:`swarmpc.obstacles.fcl_geometry`, ``swarmpc verify``) then measure below the
        plane against ``piece`` and clip the continuous checks to z >= z_b. Default None:
        the pieces are the solid."""
        return None

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Analytic signed distance of points (..., 3) to the surface (m), shape (...)."""
        pts = np.asarray(points, dtype=float)
        f = specialise(type(self).sdf, "numpy")
        return np.asarray(f(pts[..., 0], pts[..., 1], pts[..., 2], self.parameter_row()))

    def describe(self) -> str:
        """One-line description for summaries and figure legends."""
        return f"{self.kind} {self.name}"

    # --- moving obstacles: a constant velocity known to the UAVs --------------------------
    # The geometry (parameter row, sdf, FCL object) is the obstacle at t = 0; at time t it is
    # translated by velocity * t. Works for every obstacle kind, built-in or plugin.
    @property
    def velocity(self) -> np.ndarray:
        """Constant velocity (m/s), shape (3,); zeros for a static obstacle."""
        return np.array(getattr(self, "_velocity", (0.0, 0.0, 0.0)), dtype=float)

    @property
    def moving(self) -> bool:
        """Whether the obstacle has a non-zero velocity."""
        return bool(np.any(self.velocity != 0.0))

    def with_velocity(self, velocity: Any) -> Obstacle:
        """A copy of this obstacle moving at ``velocity`` (m/s, 3 finite numbers)."""
        v = np.asarray(velocity, dtype=float).reshape(-1)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"velocity must be 3 finite numbers (m/s), got {velocity!r}")
        out = copy.copy(self)
        object.__setattr__(out, "_velocity", tuple(float(x) for x in v))
        return out

    def displacement(self, t: float) -> np.ndarray:
        """Translation (m) of the obstacle at time ``t`` (s) from its t = 0 geometry, (3,)."""
        return self.velocity * float(t)

    def signed_distance_at(self, points: np.ndarray, t: Any) -> np.ndarray:
        """Signed distance (m) of points (..., 3) to the obstacle at time(s) ``t`` (s);
        ``t`` broadcasts against the points' leading axes."""
        if not self.moving:
            return self.signed_distance(points)
        t = np.asarray(t, dtype=float)[..., None]
        return self.signed_distance(np.asarray(points, dtype=float) - self.velocity * t)

    def activation_at(self, state: np.ndarray, t: float, settings: Any) -> Activation:
        """:meth:`activation` for the obstacle at time ``t``: computed in the obstacle's frame
        (the UAV's position minus the displacement, its velocity minus the obstacle's, on
        the kinematic state ``[x, y, v_h, psi, z, v_z]`` of :meth:`MotionModel.
        kinematic_state`), the term centres and altitude targets moved back to the world
        frame."""
        if not self.moving:
            return self.activation(state, settings)
        d = self.displacement(t)
        vel = self.velocity
        x = np.array(state, dtype=float)
        vx = x[2] * np.sin(x[3]) - vel[0]
        vy = x[2] * np.cos(x[3]) - vel[1]
        x[0] -= d[0]
        x[1] -= d[1]
        x[4] -= d[2]
        x[2] = np.hypot(vx, vy)
        x[3] = np.arctan2(vx, vy)
        x[5] -= vel[2]
        act = self.activation(x, settings)
        xy = act.xy_term
        zt = act.z_term
        return dataclasses.replace(
            act,
            xy_term=None if xy is None else (xy[0] + d[0], xy[1] + d[1], xy[2]),
            z_term=None if zt is None else (zt[0] + d[2], zt[1]),
        )


@dataclasses.dataclass(kw_only=True)
class SolveResult:
    """Outcome of one solve, with the field names of scipy's OptimizeResult.

    ``fun`` and ``violation`` are always recomputed by the shared numeric problem
    definition, whichever solver produced ``x``.

    Attributes
    ----------
    x
        Free decision variables (physical units), shape (n_free,).
    U
        Full control sequence, shape (N_m, n_u): controls of the control horizon.
    fun
        Total cost J = J_xy + J_z (eqs. 21-22).
    fun_xy, fun_z
        Horizontal and vertical parts of the cost.
    violation
        Sum of positive parts of the hard-constraint rows (shared definition).
    feasible
        ``violation <= feasibility_tolerance`` of the problem.
    success
        The solver reports convergence (for population solvers: a feasible answer).
    status, message
        Solver specific status code and text.
    nit, nfev
        Iterations and function evaluations.
    wall_time
        Wall-clock time of the solve (s).
    fallback
        Which documented fallback produced ``x`` (``None`` when the solver's own answer was
        used), e.g. ``"first_feasible"``, ``"least_violation"``, ``"shifted_plan"``.
    trajectory
        Predicted states, shape (N_p + 1, n_x).
    """

    x: np.ndarray
    U: np.ndarray
    fun: float
    fun_xy: float
    fun_z: float
    violation: float
    feasible: bool
    success: bool
    status: int | str
    message: str
    nit: int
    nfev: int
    wall_time: float
    fallback: str | None = None
    trajectory: np.ndarray | None = None
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)


class Solver(abc.ABC):
    """A solver of :class:`swarmpc.framework.core.problem.MPCProblem` instances.

    Options are keyword-only constructor arguments with documented defaults; ``solve`` must be
    deterministic for a given ``rng`` state and never return NaN controls.
    """

    name: ClassVar[str] = ""
    #: decoupling used when the settings say ``"auto"`` (``"semi"`` or ``"coupled"``)
    preferred_decoupling: ClassVar[str] = "semi"

    @abc.abstractmethod
    def solve(
        self, problem: Any, warm_start: np.ndarray | None, rng: np.random.Generator
    ) -> SolveResult:
        """Solve ``problem`` from ``warm_start`` (full control sequence (N_m, n_u) or None)."""

    def options(self) -> dict[str, Any]:
        """The solver's options (for records and summaries)."""
        if dataclasses.is_dataclass(self):
            return dataclasses.asdict(self)
        return {}


#: signature of a factory that builds a solver from options
SolverFactory = Callable[..., Solver]

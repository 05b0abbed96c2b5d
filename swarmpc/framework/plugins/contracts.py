"""Contract checks for plugin authors: :func:`check_model`, :func:`check_obstacle`,
:func:`check_solver`.

Each function runs every check of its contract, collects every failure, and raises one
:class:`ContractError` (a :class:`~swarmpc.framework.core.errors.PluginError`) listing all of them;
it returns None when the plugin passes. swarmpc's own test suite runs the same checks over
every registered plugin (``tests/test_contracts.py``), so a plugin author can do::

    from swarmpc.framework.plugins.contracts import check_obstacle
    check_obstacle(MyObstacle)

Hooks a plugin provides for its contract test
---------------------------------------------
``MotionModel.example_state()`` (classmethod, required)
    A state vector, shape (n_x,), strictly inside the model's bounds (e.g. speed between its
    minimum and maximum). The numeric checks (tuple lengths, the midpoint of the control box
    being feasible, numpy / numba / CasADi agreement) are evaluated at this state and at the
    model built with default arguments (``Model()``), with ``parameter_vector(0.5)``.
``Obstacle.example_config()`` (classmethod; required unless ``example_config=`` is passed)
    A scenario table (``dict``) that ``from_config(table, "obstacles[0]")`` accepts.

Checks that need an optional package which is not installed (fcl for
``Obstacle.fcl_geometry``) are skipped with a :class:`ContractWarning`.
"""

from __future__ import annotations

import inspect
import math
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.control.simulator import make_solver
from swarmpc.framework.control.uav_controller import NeighbourPlan, UAVController, reference_rows
from swarmpc.framework.core.errors import ConfigurationError, MissingDependencyError, PluginError
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import namespace, specialise
from swarmpc.framework.core.protocols import MotionModel, Obstacle, Solver, SolveResult
from swarmpc.framework.core.settings import MPCSettings
from swarmpc.framework.plugins.contract_instances import contract_problems
from swarmpc.obstacles.fcl_geometry import fcl_pieces, fcl_signed_distance
from swarmpc.obstacles.sphere import Sphere

__all__ = ["ContractError", "ContractWarning", "check_model", "check_obstacle", "check_solver"]

#: agreement tolerance between the numpy, numba and CasADi specialisations (relative)
BACKEND_RTOL = 1e-9
#: tolerance of the midpoint-of-the-box feasibility check (constraint rows g <= tol)
FEASIBILITY_TOL = 1e-9

#: how far past a face of the control box the contract probes (in the control's units, or
#: relative to the bound where that is larger): a control that far outside must break a row
BOX_PROBE = 1e-3
#: time step (s) used for ``parameter_vector`` in the model checks
CONTRACT_DT = 0.5
#: number of random points of the obstacle SDF agreement check
N_SDF_POINTS = 50

#: slack of the 1-Lipschitz check of an obstacle's sdf: |f(p) - f(q)| <= (1 + rtol) |p - q|
#: + atol (the regularised norms of :mod:`swarmpc.framework.core.geometry` bend a distance by
#: at most 1e-7 m)
LIPSCHITZ_RTOL, LIPSCHITZ_ATOL = 1e-6, 1e-6

#: how far (m) the sdf may exceed FCL's distance to the obstacle's own geometry
#: (``fcl_geometry()``; FCL's GJK narrow phase of general convex shapes is good to ~1e-6 m)
SDF_FCL_ATOL = 1e-4


class ContractError(PluginError):
    """A plugin violates its contract.

    Attributes
    ----------
    plugin
        Description of the checked plugin (``"module:Class"``).
    failures
        One message per failed check.
    """

    def __init__(self, plugin: str, contract: str, failures: Sequence[str]):
        self.plugin = plugin
        self.failures = list(failures)
        lines = "\n".join(f"  - {f}" for f in self.failures)
        n = len(self.failures)
        super().__init__(
            f"{plugin} violates the {contract} contract ({n} failed check{'s' * (n != 1)}):\n"
            f"{lines}"
        )


class ContractWarning(UserWarning):
    """A contract check was skipped (e.g. an optional dependency is not installed)."""


class _Collector:
    """Collects failure messages; ``run`` turns an exception into a failure."""

    def __init__(self) -> None:
        self.failures: list[str] = []

    def fail(self, message: str) -> None:
        self.failures.append(message)

    def check(self, ok: bool, message: str) -> bool:
        if not ok:
            self.failures.append(message)
        return ok

    def run(self, what: str, func: Callable[[], Any]) -> Any:
        """Call ``func``; on an exception record ``what`` with the error and return None."""
        try:
            return func()
        except Exception as exc:  # a plugin may raise anything; report it as a failure
            where = traceback.extract_tb(exc.__traceback__)[-1]
            self.failures.append(
                f"{what} raised {type(exc).__name__}: {exc} (at {where.filename}:{where.lineno})"
            )
            return None

    def raise_if_failed(self, plugin: str, contract: str) -> None:
        if self.failures:
            raise ContractError(plugin, contract, self.failures)


def _describe(cls: type) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _split(plugin: Any) -> tuple[type, Any]:
    return (plugin, None) if isinstance(plugin, type) else (type(plugin), plugin)


def _is_staticmethod(cls: type, name: str) -> bool:
    try:
        return isinstance(inspect.getattr_static(cls, name), staticmethod)
    except AttributeError:
        return False


def _is_classmethod(cls: type, name: str) -> bool:
    try:
        return isinstance(inspect.getattr_static(cls, name), classmethod)
    except AttributeError:
        return False


def _floats(values: Any, what: str) -> np.ndarray:
    """A tuple of scalars -> float array (n,); raises TypeError with ``what`` otherwise."""
    if not isinstance(values, tuple):
        raise TypeError(f"{what} must return a tuple, got {type(values).__name__}")
    out = []
    for i, v in enumerate(values):
        a = np.asarray(v, dtype=float)
        if a.shape != ():
            raise TypeError(f"{what}: item {i} is not a scalar (shape {a.shape})")
        out.append(float(a))
    return np.array(out, dtype=float)


def _agree(a: np.ndarray, b: np.ndarray, rtol: float = BACKEND_RTOL) -> bool:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return False
    scale = np.maximum(1.0, np.maximum(np.abs(a), np.abs(b)))
    return bool(np.all(np.abs(a - b) <= rtol * scale))


def _worst(a: np.ndarray, b: np.ndarray) -> str:
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape:
        return f"shapes {a.shape} and {b.shape}"
    i = int(np.argmax(np.abs(a - b)))
    return f"worst at index {i}: {a[i]!r} vs {b[i]!r}"


def _casadi_function(func: Callable, sizes: Sequence[int], name: str) -> Callable[..., np.ndarray]:
    """CasADi-specialise ``func``, call it on SX symbols of ``sizes`` (0 = scalar) and return a
    numeric evaluator returning the stacked outputs as a float vector."""
    ca = require("casadi")
    f = specialise(func, "casadi")
    syms = [ca.SX.sym(f"a{i}", max(n, 1)) for i, n in enumerate(sizes)]
    args = [s[0] if n == 0 else s for s, n in zip(syms, sizes, strict=True)]
    out = f(*args)
    items = out if isinstance(out, tuple) else (out,)
    fn = ca.Function(name, syms, [ca.vertcat(*[ca.SX(o) for o in items])])

    def evaluate(*values: Any) -> np.ndarray:
        return np.asarray(fn(*values), dtype=float).ravel()

    return evaluate


def _backend_available(backend: str, cls: type) -> bool:
    """The math backend can be built; else warn (ContractWarning) that its checks are skipped."""
    try:
        namespace(backend)
    except MissingDependencyError as exc:
        warnings.warn(
            f"contract check of {cls.__qualname__}: {backend} agreement not checked ({exc})",
            ContractWarning,
            stacklevel=4,
        )
        return False
    return True


# --- motion models --------------------------------------------------------------------------


def check_model(model: type[MotionModel] | MotionModel, *, fly: bool = True) -> None:
    """Check a motion model against the :class:`~swarmpc.framework.core.protocols.MotionModel`
    contract.

    Parameters
    ----------
    model
        The model class (built with default arguments) or an instance.
    fly
        Also check the seam's hooks and fly one closed-loop MPC step with the model
        (:func:`_check_model_flight`; compiles the model's kernels, tens of seconds the first
        time). Default True.

    Raises
    ------
    ContractError
        Listing every failed check: layout attributes; ``parameter_vector(0.5)`` a finite 1-D
        float array; ``step`` / ``constraint_rows`` / ``control_box`` static methods returning
        tuples of n_x / n_constraint_rows / 2 n_u scalars; ``hold_control`` finite (n_u,);
        the midpoint of the control box feasible for one step from ``example_state()``
        (rows <= 1e-9); every face of the control box held by a row (a control just outside
        the box breaks one, :func:`_check_box_in_rows`); numba and CasADi specialisations
        equal to numpy's to 1e-9 relative;
        with ``fly``, the hooks of the seam consistent and one closed-loop step applying a
        finite control inside the admissible box.
    """
    cls, inst = _split(model)
    plugin = _describe(cls)
    c = _Collector()
    if not c.check(
        issubclass(cls, MotionModel),
        f"{cls.__qualname__} is not a subclass of swarmpc.framework.protocols.MotionModel",
    ):
        c.raise_if_failed(plugin, "motion-model")

    c.check(
        isinstance(cls.name, str) and bool(cls.name),
        f"class attribute 'name' must be a non-empty str, got {cls.name!r}",
    )
    layout_ok = True
    for attr in ("state_names", "control_names"):
        v = getattr(cls, attr, None)
        layout_ok &= c.check(
            isinstance(v, tuple) and len(v) > 0 and all(isinstance(s, str) for s in v),
            f"{attr} must be a non-empty tuple of str, got {v!r}",
        )
    n_x = len(cls.state_names) if isinstance(cls.state_names, tuple) else 0
    n_u = len(cls.control_names) if isinstance(cls.control_names, tuple) else 0
    pi = cls.position_indices
    c.check(
        isinstance(pi, tuple)
        and len(pi) == 3
        and all(isinstance(i, int) and 0 <= i < n_x for i in pi),
        f"position_indices must be a tuple of 3 ints in range(n_x={n_x}), got {pi!r}",
    )
    c.check(
        cls.yaw_index is None or (isinstance(cls.yaw_index, int) and 0 <= cls.yaw_index < n_x),
        f"yaw_index must be None or an int in range(n_x={n_x}), got {cls.yaw_index!r}",
    )
    vi = cls.velocity_indices
    c.check(
        vi is None
        or (
            isinstance(vi, tuple)
            and len(vi) == 3
            and all(isinstance(i, int) and 0 <= i < n_x for i in vi)
        ),
        f"velocity_indices must be None or a tuple of 3 ints in range(n_x={n_x}), got {vi!r}",
    )
    c.check(
        isinstance(cls.position_delay_steps, int) and cls.position_delay_steps >= 0,
        f"position_delay_steps must be an int >= 0, got {cls.position_delay_steps!r}",
    )
    rn = cls.constraint_row_names
    n_g = cls.n_constraint_rows
    c.check(
        isinstance(rn, tuple) and all(isinstance(s, str) for s in rn),
        f"constraint_row_names must be a tuple of str, got {rn!r}",
    )
    c.check(
        isinstance(n_g, int) and isinstance(rn, tuple) and n_g == len(rn),
        f"n_constraint_rows ({n_g!r}) must equal len(constraint_row_names) "
        f"({len(rn) if isinstance(rn, tuple) else '?'})",
    )
    statics_ok = True
    for fn in ("step", "constraint_rows", "control_box"):
        statics_ok &= c.check(
            _is_staticmethod(cls, fn),
            f"{fn} must be a @staticmethod written over swarmpc.framework.mathops",
        )

    if inst is None:
        inst = c.run(f"{cls.__qualname__}() (construction with default arguments)", cls)
    if inst is None or not layout_ok:
        c.raise_if_failed(plugin, "motion-model")

    mp = c.run(f"parameter_vector({CONTRACT_DT})", lambda: inst.parameter_vector(CONTRACT_DT))
    if mp is not None:
        mp_ok = c.check(
            isinstance(mp, np.ndarray)
            and mp.ndim == 1
            and mp.dtype.kind == "f"
            and bool(np.all(np.isfinite(mp))),
            f"parameter_vector({CONTRACT_DT}) must be a finite 1-D float array, got {mp!r}",
        )
        if not mp_ok:
            mp = None

    x = None
    if c.check(
        _is_classmethod(cls, "example_state"),
        "missing hook: classmethod example_state() returning a state (n_x,) inside the "
        "model's bounds (see swarmpc.framework.contracts)",
    ):
        xs = c.run("example_state()", cls.example_state)
        if xs is not None:
            xs = np.asarray(xs, dtype=float)
            if c.check(
                xs.shape == (n_x,) and bool(np.all(np.isfinite(xs))),
                f"example_state() must be a finite array of shape ({n_x},), got {xs!r}",
            ):
                x = xs
    if mp is None or not statics_ok:
        c.raise_if_failed(plugin, "motion-model")
    feasibility = x is not None
    if x is None:  # the shape checks can still run on a zero state
        x = np.zeros(n_x)

    u_hold = c.run("hold_control(x)", lambda: inst.hold_control(x))
    if u_hold is not None:
        u_hold = np.asarray(u_hold, dtype=float)
        if not c.check(
            u_hold.shape == (n_u,) and bool(np.all(np.isfinite(u_hold))),
            f"hold_control(x) must return a finite array of shape ({n_u},), got {u_hold!r}",
        ):
            u_hold = None
    if u_hold is None:
        u_hold = np.zeros(n_u)

    step_np = specialise(cls.step, "numpy")
    rows_np = specialise(cls.constraint_rows, "numpy")
    box_np = specialise(cls.control_box, "numpy")

    def sized(name: str, values: Any, n: int) -> np.ndarray | None:
        arr = c.run(name, lambda: _floats(values, name))
        if arr is None:
            return None
        if not c.check(len(arr) == n, f"{name} must return {n} values, got {len(arr)}"):
            return None
        c.check(bool(np.all(np.isfinite(arr))), f"{name} returned non-finite values {arr!r}")
        return arr

    xn_hold = c.run("step(x, hold_control(x), mp)", lambda: step_np(x, u_hold, mp))
    xn_hold = None if xn_hold is None else sized("step", xn_hold, n_x)
    box = c.run("control_box(x, mp)", lambda: box_np(x, mp))
    box = None if box is None else sized("control_box", box, 2 * n_u)
    if xn_hold is not None:
        g = c.run("constraint_rows(x, xn, u, mp)", lambda: rows_np(x, xn_hold, u_hold, mp))
        if g is not None:
            sized("constraint_rows", g, n_g)

    controls = [("hold_control(x)", u_hold)]
    if box is not None:
        lo, hi = box[0::2], box[1::2]
        c.check(bool(np.all(lo <= hi)), f"control_box lower bounds {lo} exceed upper {hi}")
        u_mid = 0.5 * (lo + hi)
        u_rand = lo + np.random.default_rng(0).uniform(size=n_u) * (hi - lo)
        controls.append(("the midpoint of control_box", u_mid))
        controls.append(("a random point of control_box", u_rand))
        if feasibility:
            xn = c.run("step at the box midpoint", lambda: _floats(step_np(x, u_mid, mp), "step"))
            if xn is not None and len(xn) == n_x:
                g = c.run(
                    "constraint_rows at the box midpoint",
                    lambda: _floats(rows_np(x, xn, u_mid, mp), "constraint_rows"),
                )
                if g is not None and len(g) == n_g:
                    bad = [
                        f"{rn[i] if i < len(rn) else i}: {g[i]:.3g}"
                        for i in np.flatnonzero(g > FEASIBILITY_TOL)
                    ]
                    c.check(
                        not bad,
                        "controls at the midpoint of control_box violate constraint rows "
                        f"after one step from example_state(): {', '.join(bad)}",
                    )
            c.run(
                "controls just outside control_box",
                lambda: _check_box_in_rows(c, cls, x, lo, hi, mp, step_np, rows_np),
            )

    _check_model_backends(c, cls, x, controls, mp, n_x, n_u)
    if fly and x is not None and not c.failures:
        _check_model_flight(c, inst, x)
    c.raise_if_failed(plugin, "motion-model")


def _check_box_in_rows(
    c: _Collector,
    cls: type[MotionModel],
    x: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    mp: np.ndarray,
    step_np: Any,
    rows_np: Any,
) -> None:
    """Every face of the control box at ``x`` must be held by a constraint row: a control one
    :data:`BOX_PROBE` past a finite bound (the other components at the box's midpoint) must
    break a row after one step.

    A solver that plans in physical units (IPOPT) sees the rows only. Where the rows do not
    hold the box, it returns plans outside it, the controller clips the applied control into
    the box, and the UAV no longer flies the plan that was certified (found on
    ``paper_double_integrator`` with IPOPT, whose acceleration bounds were only the box:
    1.07 m into an obstacle; :mod:`swarmpc.models.double_integrator`).
    """
    mid = 0.5 * (lo + hi)
    loose = []
    for i in range(len(lo)):
        for side, bound, sign in (("lower", lo[i], -1.0), ("upper", hi[i], 1.0)):
            if not np.isfinite(bound):
                continue
            u = mid.copy()
            u[i] = bound + sign * max(BOX_PROBE, BOX_PROBE * abs(bound))
            xn = _floats(step_np(x, u, mp), "step")
            g = _floats(rows_np(x, xn, u, mp), "constraint_rows")
            if not np.any(g > FEASIBILITY_TOL):
                loose.append(f"{cls.control_names[i]} past its {side} bound {bound:.6g}")
    c.check(
        not loose,
        "control_box is not held by constraint_rows: from example_state() a control just "
        f"outside the box keeps every row ({'; '.join(loose)}); a solver that plans in "
        "physical units (IPOPT) would return plans outside the box, which the controller "
        "clips, so the UAV would not fly the certified plan: add a row for each face of the box",
    )


def _check_model_flight(c: _Collector, model: MotionModel, x: np.ndarray) -> None:
    """The seam's hooks and one closed-loop MPC step with the model.

    ``kinematics``, ``kinematic_state`` (consistent with each other),
    ``state_from_kinematics`` (inverts ``kinematic_state``), ``max_speed``, ``rate_limits``
    and ``brake_control`` at ``example_state()``; then one step of
    :class:`~swarmpc.framework.control.uav_controller.UAVController` (APCMPIO, the paper's settings)
    with a sphere 40 m ahead and a higher-priority neighbour 10 m to the side: the applied
    control must be finite and inside the admissible box, and the model's step under it
    finite.
    """
    dt = CONTRACT_DT
    kin = c.run("kinematics(example_state())", lambda: model.kinematics(x))
    ks = c.run("kinematic_state(example_state())", lambda: model.kinematic_state(x))
    if kin is None or ks is None:
        return
    pos, vel = (np.asarray(a, dtype=float) for a in kin)
    ks = np.asarray(ks, dtype=float)
    if not (
        c.check(
            pos.shape == (3,) and vel.shape == (3,) and bool(np.all(np.isfinite([pos, vel]))),
            f"kinematics(x) must return finite (position (3,), velocity (3,)), got {kin!r}",
        )
        and c.check(
            ks.shape == (6,) and bool(np.all(np.isfinite(ks))),
            f"kinematic_state(x) must return 6 finite numbers [x, y, v_h, psi, z, v_z], got {ks!r}",
        )
    ):
        return
    c.check(
        bool(np.allclose(ks[[0, 1, 4]], pos)) and abs(ks[2] - np.hypot(*vel[:2])) < 1e-9,
        f"kinematic_state(x) {ks} disagrees with kinematics(x) (position {pos}, velocity {vel})",
    )
    back = c.run(
        "state_from_kinematics(kinematic_state(x))",
        lambda: model.state_from_kinematics(ks[[0, 1, 4]], ks[2], ks[3], ks[5]),
    )
    if back is not None:
        again = c.run(
            "kinematic_state(state_from_kinematics(...))", lambda: model.kinematic_state(back)
        )
        if again is not None:
            c.check(
                bool(np.allclose(np.asarray(again, float)[[0, 1, 2, 4, 5]], ks[[0, 1, 2, 4, 5]])),
                "state_from_kinematics does not invert kinematic_state: "
                f"{ks} -> {np.asarray(back)} -> {np.asarray(again)}",
            )
    vmax = c.run("max_speed()", model.max_speed)
    if vmax is not None:
        c.check(
            isinstance(vmax, int | float) and vmax > 0 and not math.isnan(vmax),
            f"max_speed() must be a positive number (inf: no bound), got {vmax!r}",
        )
        c.check(
            not vmax < float(np.linalg.norm(vel)) - 1e-9,
            f"max_speed() = {vmax!r} is below the speed of example_state() "
            f"({float(np.linalg.norm(vel)):.6g} m/s)",
        )
    rates = c.run("rate_limits()", model.rate_limits)
    if rates is not None:
        c.check(
            isinstance(rates, tuple | list)
            and len(rates) == 3
            and all(r is None or (isinstance(r, int | float) and r > 0) for r in rates),
            f"rate_limits() must return 3 entries, each None or a positive number, got {rates!r}",
        )
    lo, hi = model.admissible_box(x, dt)
    ub = c.run("brake_control(x, lo, hi, dt)", lambda: model.brake_control(x, lo, hi, dt))
    if ub is not None:
        ub = np.asarray(ub, dtype=float)
        c.check(
            ub.shape == (model.n_u,) and bool(np.all(np.isfinite(ub))),
            f"brake_control must return a finite control ({model.n_u},), got {ub!r}",
        )
    if c.failures:
        return

    settings = MPCSettings()
    heading = ks[3]
    ahead = np.array([np.sin(heading), np.cos(heading), 0.0])
    side = np.array([np.cos(heading), -np.sin(heading), 0.0])
    speed = max(ks[2], 1.0)
    rows = reference_rows(settings, model, dt)
    s = np.arange(rows)[:, None] * dt * speed
    ref = np.column_stack([pos + s * ahead, np.full(rows, heading)])
    centre = pos + 40.0 * ahead
    ball = Sphere(
        name="ahead", x=float(centre[0]), y=float(centre[1]), z=float(pos[2]), radius=10.0
    )
    ctrl = c.run(
        "UAVController(model=..., obstacles=(a sphere,), solver=apcmpio)",
        lambda: UAVController(
            uav_id=0,
            model=model,
            obstacles=(ball,),
            settings=settings,
            solver=make_solver("apcmpio"),
            dt=dt,
        ),
    )
    if ctrl is None:
        return
    track = pos + 10.0 * side + s[: settings.horizon_long + 1] * ahead
    plan = NeighbourPlan(uav_id=1, positions=track, priority=1)
    rec = c.run(
        "UAVController.step (one closed-loop step next to a sphere and a neighbour)",
        lambda: ctrl.step(0, x, ref, [plan], priority=2),
    )
    if rec is None:
        return
    u = np.asarray(rec.control, dtype=float)
    ok = c.check(
        u.shape == (model.n_u,) and bool(np.all(np.isfinite(u))),
        f"the closed-loop step applied a non-finite control {u!r} (status {rec.status})",
    )
    if ok:
        tol = 1e-9 * (1.0 + np.abs(np.r_[lo, hi]).max())
        c.check(
            bool(np.all(u >= lo - tol) and np.all(u <= hi + tol)),
            f"the closed-loop step applied {u} outside the admissible box [{lo}, {hi}]",
        )
        xn = model.step_batch(x, u, dt)
        c.check(
            bool(np.all(np.isfinite(xn))),
            f"the model's step from example_state() under the applied control is not finite: {xn}",
        )


def _check_model_backends(
    c: _Collector,
    cls: type,
    x: np.ndarray,
    controls: list[tuple[str, np.ndarray]],
    mp: np.ndarray,
    n_x: int,
    n_u: int,
) -> None:
    """numba and CasADi specialisations of step / constraint_rows / control_box vs numpy."""
    fns = {
        "step": cls.step,
        "constraint_rows": cls.constraint_rows,
        "control_box": cls.control_box,
    }
    n_mp = len(mp)
    cases: list[tuple[str, str, tuple]] = []  # (function, label, numeric args)
    for label, u in controls:
        try:
            xn = _floats(specialise(cls.step, "numpy")(x, u, mp), "step")
        except Exception:  # already reported by the numpy checks
            continue
        cases.append(("step", label, (x, u, mp)))
        cases.append(("constraint_rows", label, (x, xn, u, mp)))
    cases.append(("control_box", "", (x, mp)))
    sizes = {
        "step": (n_x, n_u, n_mp),
        "constraint_rows": (n_x, n_x, n_u, n_mp),
        "control_box": (n_x, n_mp),
    }

    ref: dict[tuple[str, str], np.ndarray] = {}
    for fn, label, args in cases:
        try:
            ref[(fn, label)] = _floats(specialise(fns[fn], "numpy")(*args), fn)
        except Exception:  # already reported by the numpy checks
            pass

    for backend in ("numba", "casadi"):
        if not _backend_available(backend, cls):
            continue
        for fn, label, args in cases:
            if (fn, label) not in ref:
                continue
            where = f"{fn} ({backend}{', ' + label if label else ''})"

            def evaluate(fn: str = fn, args: tuple = args, backend: str = backend) -> Any:
                if backend == "numba":
                    return _floats(specialise(fns[fn], "numba")(*args), fn)
                return _casadi_function(fns[fn], sizes[fn], fn)(*args)

            got = c.run(where, evaluate)
            if got is not None:
                want = ref[(fn, label)]
                c.check(
                    _agree(got, want),
                    f"{where} disagrees with numpy beyond {BACKEND_RTOL:g} relative: "
                    f"{_worst(got, want)}",
                )


# --- obstacles ------------------------------------------------------------------------------


def _sdf_values(f_np: Callable, prm: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The numpy sdf on points ``p`` (n, 3), as n floats (a constant sdf broadcast)."""
    return np.broadcast_to(np.asarray(f_np(p[:, 0], p[:, 1], p[:, 2], prm), float), len(p))


def _sdf_points(f_np: Callable, prm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``N_SDF_POINTS`` points (n, 3) around the obstacle: near its surface and inside/outside.

    The obstacle's deepest point is located by a derivative-free search on the numpy SDF
    (seeded from the origin, the parameter row's coordinate triples and a wide cloud), then
    points are drawn around it at a few multiples of its depth; the 20 closest to the surface
    (where ``select`` branches switch) and 30 others are kept.
    """

    def sdf(p: np.ndarray) -> np.ndarray:
        return _sdf_values(f_np, prm, p)

    scale = max(10.0, 2.0 * float(np.max(np.abs(prm))) if prm.size else 10.0)
    seeds = [np.zeros(3)] + [prm[i : i + 3] for i in range(max(len(prm) - 2, 0))]
    cloud = np.vstack([np.array(seeds), rng.uniform(-scale, scale, size=(4000, 3))])
    values = sdf(cloud)
    best = cloud[int(np.argmin(values))]
    best_v = float(np.min(values))
    sigma = scale / 10.0
    for _ in range(150):
        trial = best + sigma * rng.standard_normal((64, 3))
        v = sdf(trial)
        i = int(np.argmin(v))
        if v[i] < best_v:
            best, best_v = trial[i], float(v[i])
        else:
            sigma *= 0.8
        if sigma < 1e-6 * scale:
            break
    depth = max(abs(best_v), 1.0)
    pool = np.vstack([best + s * depth * rng.standard_normal((600, 3)) for s in (1.0, 3.0, 10.0)])
    order = np.argsort(np.abs(sdf(pool)))
    near = pool[order[:20]]
    rest = pool[rng.choice(order[20:], size=N_SDF_POINTS - 20, replace=False)]
    return np.vstack([near, rest])


def check_obstacle(
    obstacle: type[Obstacle] | Obstacle, example_config: Mapping[str, Any] | None = None
) -> None:
    """Check an obstacle primitive against the :class:`~swarmpc.framework.core.protocols.Obstacle`
    contract.

    Parameters
    ----------
    obstacle
        The obstacle class or an instance.
    example_config
        A scenario table for ``from_config``; defaults to the class's ``example_config()``
        hook. Not needed when an instance is given.

    Raises
    ------
    ContractError
        Listing every failed check: ``kind`` a non-empty str, ``threat_rank`` an int;
        ``from_config(cfg, "obstacles[0]")`` builds it and rejects bad tables only with
        ConfigurationError; ``to_config()`` round-trips to an equal object;
        ``parameter_row()`` finite, width PARAM_WIDTH; ``sdf`` a static method whose numpy,
        numba and CasADi specialisations agree to 1e-9 on 50 points around the obstacle;
        ``signed_distance`` keeps the batch shape of (5, 3) and (2, 5, 3) points;
        ``fcl_geometry()`` returns a piece or a list of pieces, each ``(geometry,
        translation (3,))`` or ``(geometry, rotation (3, 3), translation (3,))`` (skipped
        with a :class:`ContractWarning` when fcl is not installed).
    """
    cls, obj = _split(obstacle)
    plugin = _describe(cls)
    c = _Collector()
    path = "obstacles[0]"
    if not c.check(
        issubclass(cls, Obstacle),
        f"{cls.__qualname__} is not a subclass of swarmpc.framework.protocols.Obstacle",
    ):
        c.raise_if_failed(plugin, "obstacle")

    c.check(
        isinstance(cls.kind, str) and bool(cls.kind.strip()),
        f"class attribute 'kind' must be a non-empty str, got {cls.kind!r}",
    )
    c.check(
        isinstance(cls.threat_rank, int) and not isinstance(cls.threat_rank, bool),
        f"class attribute 'threat_rank' must be an int, got {cls.threat_rank!r}",
    )
    width = cls.PARAM_WIDTH
    c.check(
        isinstance(width, int) and width > 0, f"PARAM_WIDTH must be a positive int, got {width!r}"
    )
    sdf_static = c.check(
        _is_staticmethod(cls, "sdf"),
        "sdf must be a @staticmethod written over swarmpc.framework.mathops",
    )

    cfg: Any = example_config
    if cfg is None and obj is None:
        own = _is_classmethod(cls, "example_config") and (
            cls.example_config.__func__ is not Obstacle.example_config.__func__
        )  # the protocol's default only raises
        if c.check(
            own,
            "missing hook: classmethod example_config() returning a scenario table that "
            "from_config accepts (or pass example_config=)",
        ):
            cfg = c.run("example_config()", cls.example_config)
    if cfg is not None:
        if c.check(isinstance(cfg, Mapping), f"example config must be a dict, got {cfg!r}"):
            built = c.run(
                f"from_config(example config, {path!r})", lambda: cls.from_config(cfg, path)
            )
            if built is not None and c.check(
                isinstance(built, cls),
                f"from_config returned {type(built).__name__}, not {cls.__qualname__}",
            ):
                obj = obj if obj is not None else built
    if obj is None:
        c.raise_if_failed(plugin, "obstacle")

    def bad_table() -> None:
        try:
            cls.from_config({"unexpected_key_for_contract_check": object()}, "obstacles[7]")
        except ConfigurationError as exc:
            if "obstacles[7]" not in str(exc):
                c.fail(f"from_config's ConfigurationError must name the path: {exc}")
            return
        c.fail("from_config accepted a table with an unknown key and no geometry")

    try:
        bad_table()
    except Exception as exc:  # a different exception type is the failure
        c.fail(
            "from_config must reject a bad table with ConfigurationError naming the path, "
            f"raised {type(exc).__name__}: {exc}"
        )

    c.check(
        isinstance(getattr(obj, "name", None), str),
        f"instance attribute 'name' must be a str, got {getattr(obj, 'name', None)!r}",
    )
    desc = c.run("describe()", obj.describe)
    if desc is not None:
        c.check(isinstance(desc, str), f"describe() must return a str, got {desc!r}")
    table = c.run("to_config()", obj.to_config)
    if table is not None and c.check(
        isinstance(table, Mapping), f"to_config() must return a dict, got {table!r}"
    ):
        back = c.run(f"from_config(to_config(), {path!r})", lambda: cls.from_config(table, path))
        if back is not None:
            c.check(back == obj, f"to_config() does not round-trip: {back!r} != {obj!r}")

    prm = c.run("parameter_row()", obj.parameter_row)
    if prm is not None:
        prm = np.asarray(prm)
        if not c.check(
            prm.shape == (width,) and prm.dtype.kind == "f" and bool(np.all(np.isfinite(prm))),
            f"parameter_row() must be a finite float array of shape ({width},), got {prm!r}",
        ):
            prm = None
    if prm is None or not sdf_static:
        _check_fcl(c, obj)
        c.raise_if_failed(plugin, "obstacle")

    f_np = specialise(cls.sdf, "numpy")
    pts = c.run(
        "sdf (numpy) on a point cloud", lambda: _sdf_points(f_np, prm, np.random.default_rng(0))
    )
    samples = None  # (points, the sdf's values there) once the values are well-formed
    if pts is not None:
        want = np.asarray(f_np(pts[:, 0], pts[:, 1], pts[:, 2], prm), dtype=float)
        if c.check(
            want.shape == (len(pts),) and bool(np.all(np.isfinite(want))),
            f"sdf (numpy) on arrays of {len(pts)} points must return {len(pts)} finite values",
        ):
            samples = (pts, want)

            def numba_values() -> np.ndarray:
                f = specialise(cls.sdf, "numba")
                return np.array([float(f(p[0], p[1], p[2], prm)) for p in pts])

            def casadi_values() -> np.ndarray:
                f = _casadi_function(cls.sdf, (0, 0, 0, width), "sdf")
                return np.array([f(p[0], p[1], p[2], prm)[0] for p in pts])

            for backend, func in (("numba", numba_values), ("casadi", casadi_values)):
                if not _backend_available(backend, cls):
                    continue
                got = c.run(f"sdf ({backend})", func)
                if got is not None:
                    c.check(
                        _agree(got, want),
                        f"sdf ({backend}) disagrees with numpy beyond {BACKEND_RTOL:g} "
                        f"relative on points around the obstacle: {_worst(got, want)}",
                    )
            c.run(
                "sdf (numpy) on point pairs",
                lambda: _check_sdf_lipschitz(c, f_np, prm, pts, want, np.random.default_rng(1)),
            )
            for shape in ((5, 3), (2, 5, 3)):
                p = pts[: int(np.prod(shape[:-1]))].reshape(shape)
                d = c.run(f"signed_distance(points {shape})", lambda p=p: obj.signed_distance(p))
                if d is not None:
                    d = np.asarray(d)
                    if c.check(
                        d.shape == shape[:-1],
                        f"signed_distance(points {shape}) must return shape {shape[:-1]}, "
                        f"got shape {d.shape}",
                    ):
                        c.check(
                            _agree(d.ravel(), want[: d.size]),
                            f"signed_distance(points {shape}) differs from sdf: "
                            f"{_worst(d.ravel(), want[: d.size])}",
                        )
    _check_fcl(c, obj, samples)
    c.raise_if_failed(plugin, "obstacle")


def _check_sdf_lipschitz(
    c: _Collector,
    f_np: Callable,
    prm: np.ndarray,
    pts: np.ndarray,
    f: np.ndarray,
    rng: np.random.Generator,
) -> None:
    """The sdf changes by at most the distance moved (it is 1-Lipschitz): on every pair of the
    points around the obstacle and from each of them along 8 random directions by 0.05, 0.5
    and 2 m. The continuous clearance rows and ``swarmpc verify`` bound the signed distance
    between two samples with this property, and the search skips the steps it clears; a
    steeper function (a distance scaled up, an algebraic distance) would let a UAV through an
    obstacle between two samples that every row holds. ``f``: the sdf's values on ``pts``."""
    a, b = np.triu_indices(len(pts), 1)
    p, q, dp = pts[a], pts[b], np.abs(f[a] - f[b])
    dirs = rng.standard_normal((len(pts), 8, 3))
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    base, f_base = np.repeat(pts, 8, axis=0), np.repeat(f, 8)
    for step in (0.05, 0.5, 2.0):
        moved = (pts[:, None, :] + step * dirs).reshape(-1, 3)
        p, q = np.vstack([p, base]), np.vstack([q, moved])
        dp = np.concatenate([dp, np.abs(f_base - _sdf_values(f_np, prm, moved))])
    dist = np.linalg.norm(p - q, axis=1)
    excess = dp - ((1.0 + LIPSCHITZ_RTOL) * dist + LIPSCHITZ_ATOL)
    i = int(np.argmax(excess))
    c.check(
        bool(excess[i] <= 0.0),
        "sdf is not 1-Lipschitz: it changes by "
        f"{dp[i]:.6g} m between {np.round(p[i], 4).tolist()} and {np.round(q[i], 4).tolist()}, "
        f"{dist[i]:.6g} m apart; the continuous clearance rows and verify bound the distance "
        "between two samples by the distance moved (return a signed distance, or a "
        "1-Lipschitz lower bound of it)",
    )


def _check_fcl(
    c: _Collector, obj: Obstacle, samples: tuple[np.ndarray, np.ndarray] | None = None
) -> None:
    """``fcl_geometry()`` returns well-formed pieces; given ``samples`` (points (n, 3), the
    sdf's values there (n,)), the sdf never exceeds FCL's distance to those pieces."""
    try:
        import fcl  # noqa: F401  # deferred: python-fcl (heavy)
    except ImportError as exc:
        warnings.warn(
            f"check_obstacle({type(obj).__qualname__}): fcl_geometry() not checked, fcl is "
            f"not importable ({exc})",
            ContractWarning,
            stacklevel=3,
        )
        return
    res = c.run("fcl_geometry()", obj.fcl_geometry)
    if res is None:
        return

    try:
        fcl_pieces(obj)
        problem = ""
    except (ValueError, TypeError) as exc:
        problem = str(exc)
    c.check(
        not problem,
        "fcl_geometry() must return a piece or a list of pieces, each (geometry, translation "
        f"(3,)) or (geometry, rotation (3, 3), translation (3,)): {problem}",
    )
    if problem or samples is None:
        return
    pts, sd = samples
    # the planner's geometry may be more cautious than FCL's, never less: the sdf at most the
    # distance FCL measures outside, and not positive where FCL finds the point inside
    d_fcl = c.run(
        "fcl_signed_distance(points around the obstacle)",
        lambda: np.asarray(fcl_signed_distance(obj, pts), dtype=float).reshape(-1),
    )
    if d_fcl is None:
        return
    excess = sd - (np.maximum(d_fcl, 0.0) + SDF_FCL_ATOL)
    i = int(np.argmax(excess))
    c.check(
        bool(excess[i] <= 0.0),
        f"sdf exceeds the distance to fcl_geometry(): {sd[i]:.6g} m against FCL's "
        f"{d_fcl[i]:.6g} m at {np.round(pts[i], 4).tolist()}; the planner would think the UAV "
        "farther from the obstacle than it is (the sdf must be the signed distance to the "
        "geometry, or a lower bound of it)",
    )


# --- solvers --------------------------------------------------------------------------------


def _close(a: float, b: float, rtol: float = 1e-9, atol: float = 0.0) -> bool:
    return math.isfinite(a) and math.isfinite(b) and abs(a - b) <= atol + rtol * max(abs(a), abs(b))


def check_solver(
    solver: type[Solver] | Solver, problems: Sequence[Any] | None = None, seed: int = 0
) -> None:
    """Check a solver against the :class:`~swarmpc.framework.core.protocols.Solver` contract.

    Parameters
    ----------
    solver
        The solver class (built with default options, ``cls()``) or an instance.
    problems
        MPC problems (:class:`swarmpc.framework.core.problem.MPCProblem`) to solve; default
        :func:`swarmpc.framework.plugins.contract_instances.contract_problems`.
    seed
        Seed of the ``numpy.random.Generator`` passed to ``solve``.

    Raises
    ------
    ContractError
        Listing every failed check, per problem: ``solve(problem, warm_start=None, rng)``
        returns a SolveResult with finite ``U`` (control_horizon, n_u) and ``x`` (n_free,);
        ``fun`` / ``violation`` / ``feasible`` equal ``problem.evaluate(U)`` (1e-9);
        ``wall_time >= 0``, ``nfev >= 0``; the same seed gives the same ``U``; solving from
        ``warm_start=problem.hold_plan()`` works too.
    """
    cls, inst = _split(solver)
    plugin = _describe(cls)
    c = _Collector()
    if not c.check(
        issubclass(cls, Solver),
        f"{cls.__qualname__} is not a subclass of swarmpc.framework.protocols.Solver",
    ):
        c.raise_if_failed(plugin, "solver")
    c.check(
        isinstance(cls.name, str) and bool(cls.name),
        f"class attribute 'name' must be a non-empty str, got {cls.name!r}",
    )
    if inst is None:
        inst = c.run(f"{cls.__qualname__}() (construction with default options)", cls)
        if inst is None:
            c.raise_if_failed(plugin, "solver")
    opts = c.run("options()", inst.options)
    if opts is not None:
        c.check(isinstance(opts, dict), f"options() must return a dict, got {opts!r}")
    if problems is None:
        problems = contract_problems()

    for k, problem in enumerate(problems):
        _check_one_solve(c, inst, problem, f"problem[{k}]", seed)
    c.raise_if_failed(plugin, "solver")


def _check_result(c: _Collector, problem: Any, res: Any, where: str) -> np.ndarray | None:
    """Checks of one SolveResult; returns its U when usable."""
    if not c.check(
        isinstance(res, SolveResult),
        f"{where}: solve must return a SolveResult, got {type(res).__name__}",
    ):
        return None
    shape_u = (problem.control_horizon, problem.n_u)
    U = np.asarray(res.U)
    u_ok = c.check(
        U.shape == shape_u and U.dtype.kind == "f" and bool(np.all(np.isfinite(U))),
        f"{where}: U must be a finite float array of shape {shape_u}, got shape {U.shape}",
    )
    x = np.asarray(res.x)
    c.check(
        x.shape == (problem.n_free,) and bool(np.all(np.isfinite(x))),
        f"{where}: x must be a finite array of shape ({problem.n_free},), got shape {x.shape}",
    )
    c.check(
        _is_nonneg_number(res.wall_time), f"{where}: wall_time must be >= 0, got {res.wall_time!r}"
    )
    c.check(_is_nonneg_number(res.nfev), f"{where}: nfev must be >= 0, got {res.nfev!r}")
    if not u_ok:
        return None
    ev = c.run(f"{where}: problem.evaluate(U)", lambda: problem.evaluate(U))
    if ev is not None:
        c.check(
            _close(float(res.fun), float(ev.cost), rtol=1e-9, atol=1e-12),
            f"{where}: fun = {res.fun!r} but problem.evaluate(U).cost = {ev.cost!r}",
        )
        c.check(
            _close(float(res.violation), float(ev.violation), rtol=1e-9, atol=1e-9),
            f"{where}: violation = {res.violation!r} but problem.evaluate(U).violation = "
            f"{ev.violation!r}",
        )
        c.check(
            bool(res.feasible) == bool(ev.feasible),
            f"{where}: feasible = {res.feasible!r} but problem.evaluate(U).feasible = "
            f"{ev.feasible!r}",
        )
    return U


def _is_nonneg_number(v: Any) -> bool:
    try:
        return not isinstance(v, bool) and math.isfinite(float(v)) and float(v) >= 0
    except (TypeError, ValueError):
        return False


def _check_one_solve(c: _Collector, inst: Solver, problem: Any, label: str, seed: int) -> None:
    def solve(warm: Any) -> Any:
        return inst.solve(problem, warm_start=warm, rng=np.random.default_rng(seed))

    res1 = c.run(f"{label}: solve(warm_start=None)", lambda: solve(None))
    U1 = None if res1 is None else _check_result(c, problem, res1, f"{label} (cold)")
    res2 = c.run(f"{label}: second solve with the same seed", lambda: solve(None))
    if U1 is not None and res2 is not None and isinstance(res2, SolveResult):
        c.check(
            np.array_equal(np.asarray(res2.U), U1),
            f"{label}: two solves with the same seed ({seed}) returned different U "
            f"(max difference {np.max(np.abs(np.asarray(res2.U, float) - U1)):.3g})"
            if np.shape(res2.U) == U1.shape
            else f"{label}: two solves with the same seed returned U of different shapes",
        )
    hold = c.run(f"{label}: problem.hold_plan()", problem.hold_plan)
    if hold is not None:
        res3 = c.run(f"{label}: solve(warm_start=hold_plan())", lambda: solve(hold))
        if res3 is not None:
            _check_result(c, problem, res3, f"{label} (warm start)")

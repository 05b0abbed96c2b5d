"""The MPC problem of one UAV at time k: parameters, numeric evaluation, symbolic form.

:class:`MPCProblem` holds everything decided before the solve (docs/paper_reading.md: terms switched
from the state at k, the horizon, the priority-ordered neighbour plans, the required
clearances) as arrays in the layout documented in :mod:`swarmpc.framework.core.kernel`. It is
evaluated by the one kernel, compiled by numba (:meth:`MPCProblem.evaluate`, population
solvers) or traced with CasADi (:func:`symbolic_problem`, IPOPT).
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core import compile_cache
from swarmpc.framework.core import kernel as _k
from swarmpc.framework.core.lazy import require
from swarmpc.framework.core.mathops import specialise
from swarmpc.framework.core.protocols import MotionModel, Obstacle
from swarmpc.framework.core.settings import HAZARD_ORDERS

_LOCK = threading.Lock()


def control_parts(model_cls: type[MotionModel]) -> tuple[int, ...]:
    """Which cost each control enters (eqs. 21-22): 0 the xy cost, 1 the z cost, per control.

    The model's ``control_parts``, else every control but the last in xy and the last in z
    (the paper's model: v and psi commands in xy, the altitude command in z).
    """
    part = getattr(model_cls, "control_parts", None)
    if part is None:
        nu = len(model_cls.control_names)
        part = tuple(0 if i < nu - 1 else 1 for i in range(nu))
    return tuple(int(p) for p in part)


def cost_weights(settings: Any, model_cls: type[MotionModel]) -> np.ndarray:
    """The kernel's weight vector (eqs. 10-11): Q^xy (e_x, e_y, e_psi), Q^z, the terminal
    Q^xy and Q^z, then one R entry per control in control order: the j-th control of the xy
    cost (:func:`control_parts`) takes ``R^xy[j]`` (the last entry for any further one),
    every control of the z cost ``R^z``. The paper's model: ``R^xy`` on (v_c, psi_c), ``R^z``
    on z_c. Shape (8 + n_u,)."""
    s = settings
    r, j = [], 0
    for part in control_parts(model_cls):
        if part == 0:
            r.append(s.r_xy[min(j, len(s.r_xy) - 1)])
            j += 1
        else:
            r.append(s.r_z)
    return np.array([*s.q_xy, s.q_z, *s.q_xy_terminal, s.q_z_terminal, *r], dtype=float)


def _model_globals(model_cls: type[MotionModel], backend: str) -> dict[str, Any]:
    ix, iy, iz = model_cls.position_indices
    nu = len(model_cls.control_names)
    part = control_parts(model_cls)
    return {
        "NX": len(model_cls.state_names),
        "NU": nu,
        "NROWS": model_cls.n_constraint_rows,
        "IX": ix,
        "IY": iy,
        "IZ": iz,
        "IPSI": -1 if model_cls.yaw_index is None else model_cls.yaw_index,
        "U_PART": tuple(part),
        "DELAY": model_cls.position_delay_steps,
        "model_step": specialise(model_cls.step, backend),
        "model_rows": specialise(model_cls.constraint_rows, backend),
        "model_box": specialise(model_cls.control_box, backend),
        "model_continue": specialise(model_cls.continuation, backend),
    }


def _numba_dispatch(sdfs: Sequence[Any]) -> Any:
    """Compile ``sdf_dispatch(kind, px, py, pz, prm)`` over a table of numba sdf functions."""
    lines = ["def sdf_dispatch(kind, px, py, pz, prm):"]
    for i in range(len(sdfs)):
        lines.append(f"    if kind == {i}:\n        return _f{i}(px, py, pz, prm)")
    lines.append("    return 1.0e30")
    source = "\n".join(lines)
    ns: dict[str, Any] = {f"_f{i}": f for i, f in enumerate(sdfs)}
    exec(compile(source, "<swarmpc sdf_dispatch>", "exec"), ns)  # noqa: S102
    prints = [compile_cache.fingerprint(f) for f in sdfs]
    return compile_cache.cached_njit(
        ns["sdf_dispatch"],
        "sdf_dispatch:" + ",".join(i for i, _ in prints),
        source + "".join(c for _, c in prints),
        error_model="numpy",
    )


#: the search's neighbour index cuts the plane into strips of y from this many neighbour plans
#: on (:meth:`MPCProblem._neighbour_index`; with fewer, one strip: the plans sorted by x).
#: Either way the same rows are evaluated; measured on the paper instances (5 neighbours)
#: strips cost 15 % more per candidate, on 100-UAV swarms they save 26 %
STRIPS_FROM_NEIGHBOURS = 16


@dataclasses.dataclass(frozen=True)
class CompiledKernels:
    """The numba-compiled kernel functions for one (model, obstacle-kind table)."""

    kernel: Any
    #: cost and violation of a candidate, the search's evaluator (skips the rows that
    #: provably hold: obstacle steps a carried bound clears, neighbours far at a step;
    #: kernel ``SKIP_FAR_STEPS``)
    member_eval: Any
    decode: Any
    encode: Any
    #: the same over every row (compiled on first call; tests and benchmarks compare the two)
    member_eval_full: Any


_NUMBA: dict[tuple, CompiledKernels] = {}
_EVERY_ROW = [False]  # search_over_every_row() in force


@contextlib.contextmanager
def search_over_every_row() -> Iterator[None]:
    """Within the block, the population solvers score their candidates over every row
    (:attr:`CompiledKernels.member_eval_full`) instead of skipping the rows that provably
    hold (kernel ``SKIP_FAR_STEPS``): the same plans, slower. For benchmarks that measure
    the shortcut in the same run (``benchmarks/solve_step.py --every-row``,
    ``benchmarks/closed_loop.py --modes sequential:1:every-row``) and tests. Not
    thread-safe: enter it outside the solves."""
    before = _EVERY_ROW[0]
    _EVERY_ROW[0] = True
    try:
        yield
    finally:
        _EVERY_ROW[0] = before


def numba_kernels(
    model_cls: type[MotionModel], kinds: tuple[type[Obstacle], ...]
) -> CompiledKernels:
    """Compiled kernels for ``model_cls`` and the obstacle-kind table ``kinds`` (cached)."""
    key = (model_cls, kinds)
    with _LOCK:
        if key in _NUMBA:
            return _NUMBA[key]
        g = _model_globals(model_cls, "numba")
        g["sdf_dispatch"] = _numba_dispatch([specialise(k.sdf, "numba") for k in kinds])
        g["wrap_angle"] = specialise(_k.wrap_angle, "numba")
        g["safe_inv"] = specialise(_k.safe_inv, "numba")
        g["segment_separation"] = specialise(_k.segment_separation, "numba")
        g["put_row"] = specialise(_k.put_row, "numba", inline="always")
        g["separation_row"] = specialise(_k.separation_row, "numba", g, inline="always")
        # the search's candidates skip the steps a carried bound already clears (kernel
        # SKIP_FAR_STEPS: the same cost and violation); evaluate() computes every row
        # and sum their violated rows as they write them (SUM_ROWS: the same sum)
        g_search = {**g, "SKIP_FAR_STEPS": True, "SUM_ROWS": True}
        g_search["put_row"] = specialise(_k.put_row, "numba", {"SUM_ROWS": True}, inline="always")
        g_search["_first_at_least"] = specialise(_k._first_at_least, "numba", inline="always")
        g["workspace_rows"] = specialise(_k.workspace_rows, "numba", g, inline="always")
        g_search["workspace_rows"] = specialise(
            _k.workspace_rows, "numba", g_search, inline="always"
        )
        g["obstacle_clearance_rows"] = specialise(
            _k.obstacle_clearance_rows, "numba", g, inline="always"
        )
        g_search["obstacle_clearance_rows"] = specialise(
            _k.obstacle_clearance_rows, "numba", g_search, inline="always"
        )
        # inlined at numba-IR level into member_eval and the search loops: saves passing the
        # ~20 argument arrays per candidate (measured: 0.97 -> 0.69 us per evaluation)
        kern = specialise(_k.problem_kernel, "numba", g, inline="always")
        kern_search = specialise(_k.problem_kernel, "numba", g_search, inline="always")
        dec = specialise(_k.decode, "numba", g, inline="always")
        enc = specialise(_k.encode, "numba", g)
        near = specialise(_k.near_separation_rows, "numba", g_search, inline="always")
        common = {
            "decode": dec,
            "add_violated": specialise(_k.add_violated, "numba", inline="always"),
        }
        search = {
            "problem_kernel": kern_search,
            "near_separation_rows": near,
            "workspace_rows": g_search["workspace_rows"],
        }
        mev = specialise(
            _k.member_eval, "numba", {**common, **search, "SKIP_FAR_STEPS": True}, inline="always"
        )
        mev_full = specialise(
            _k.member_eval, "numba", {**common, "problem_kernel": kern}, inline="always"
        )
        out = CompiledKernels(
            kernel=kern, member_eval=mev, decode=dec, encode=enc, member_eval_full=mev_full
        )
        _NUMBA[key] = out
        return out


def row_count(
    model: MotionModel, horizon: int, n_clearance: int, n_neighbours: int, substeps: int = 1
) -> int:
    """Rows written by :func:`swarmpc.framework.core.kernel.problem_kernel` over the (safety)
    horizon ``horizon``: eq. 5 rows per step; from step ``position_delay_steps`` on, one
    clearance row per obstacle and sub-step and one separation row per neighbour and step;
    six workspace rows per sample after ``position_delay_steps``."""
    free_steps = max(horizon - model.position_delay_steps, 0)
    return (
        horizon * model.n_constraint_rows
        + (n_clearance * max(substeps, 1) + n_neighbours + 6) * free_steps
    )


#: an unbounded workspace side in the kernel's ``wsb`` row (m): finite, so that IPOPT never
#: sees an infinite constraint value
UNBOUNDED_SIDE = 1.0e9


def deb_better(a: Any, b: Any) -> bool:
    """Deb's feasibility rule: is ``a`` better than ``b``?

    Feasible beats infeasible; among feasible the lower cost; among infeasible the lower
    violation. ``a`` and ``b`` have ``feasible``, ``violation`` and a cost as ``cost``
    (:class:`Evaluation`) or ``fun`` (:class:`~swarmpc.framework.core.protocols.SolveResult`).
    """
    if a.feasible and b.feasible:
        return _cost(a) < _cost(b)
    if a.feasible != b.feasible:
        return bool(a.feasible)
    return a.violation < b.violation


def _cost(r: Any) -> float:
    return float(r.cost if hasattr(r, "cost") else r.fun)


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Cost and constraint rows of one control sequence under the shared definition.

    Attributes
    ----------
    cost, cost_xy, cost_z
        J = J_xy + J_z (eqs. 21-22).
    rows
        Constraint rows g (n_rows,), feasible when every row is <= 0.
    violation
        Sum of the positive parts of ``rows``.
    feasible
        ``violation <= feasibility_tolerance``.
    trajectory
        Predicted states (N_p + 1, n_x).
    """

    cost: float
    cost_xy: float
    cost_z: float
    rows: np.ndarray
    violation: float
    feasible: bool
    trajectory: np.ndarray


class MPCProblem:
    """One UAV's MPC problem at time k (eqs. 9-22 with the hard constraints).

    Parameters
    ----------
    model
        The motion model (its parameter vector is evaluated at ``dt``).
    dt
        Sample period tau (s).
    x0
        State at time k, shape (n_x,).
    ref
        Desired x, y, z, psi over the horizon, shape (N_p + 1, 4).
    horizon
        Prediction horizon N_p.
    control_horizon
        N_m.
    free
        Indices of the controls that are decision variables (``(0, 1)`` for the xy
        subproblem, ``(2,)`` for z, all for the coupled problem).
    ufix
        Control sequence (N_m, n_u) supplying the non-free controls.
    weights
        ``wts`` of the kernel layout, shape (8 + n_u,).
    term_params
        ``tp`` = r^xy, R^p, barrier epsilon, r_u^xy, r_u^z.
    clearance_kinds, clearance_params, clearance_flags
        Obstacles whose clearance is constrained: kind (index into ``kind_table``), parameter
        row, and (row on, required clearance (m), convex obstacle) per obstacle.
    kind_table
        Obstacle classes in dispatch order (shared by every problem of a run).
    xy_terms, z_terms
        Active obstacle terms: rows (c_x, c_y, R^xy) and (z target, weight), at time k.
    xy_drift, z_drift
        Per step displacement (m) of each xy term's centre (n_xy, 2) and of each z term's
        target (n_z,) (moving obstacles; default zeros).
    clearance_motion
        Per clearance row: the obstacle's displacement at time k (3) and per step (3) (m)
        relative to its parameter row (moving obstacles; default zeros), shape (n_oc, 6).
    neighbours
        Higher-priority plans, shape (n_nb, N_s + 1, 3) (m).
    neighbour_flags
        (term on, separation row on, required separation) per neighbour, shape (n_nb, 3).
    feasibility_tolerance
        Shared feasibility tolerance.
    safety_horizon
        N_s >= N_p: steps over which the hard rows are evaluated, the plan continued beyond
        N_p by the model's ``continuation`` (docs/safety.md); None or anything below N_p means N_p.
    substeps
        Sub-steps per step of the continuous clearance rows (>= 1); 0: clearance at the
        samples only (the paper's rows).
    workspace_bounds
        ``[x_min, x_max, y_min, y_max, z_min, z_max]`` (m) the positions must keep (the
        required margin already applied); infinite sides are unbounded.
    tag
        What the problem is, for the hooks that record it and the logs: the controller's
        ``(uav_id, part)`` with part ``"xy"`` or ``"z"`` (the semi-decoupled subproblems),
        ``"xyz"`` (coupled) or ``"eval"`` (the full plan evaluated); None otherwise.
    hazard_order
        How :meth:`hazard_key` ranks plans that break hard rows (``mpc.hazard_order``):
        ``"earliest"`` or ``"obstacles_first"`` (docs/safety.md, "Which plan when none is
        certified").
    """

    def __init__(
        self,
        *,
        model: MotionModel,
        dt: float,
        x0: np.ndarray,
        ref: np.ndarray,
        horizon: int,
        control_horizon: int,
        free: Sequence[int],
        ufix: np.ndarray,
        weights: np.ndarray,
        term_params: np.ndarray,
        kind_table: tuple[type[Obstacle], ...],
        clearance_kinds: Sequence[int] = (),
        clearance_params: np.ndarray | None = None,
        clearance_flags: np.ndarray | None = None,
        xy_terms: np.ndarray | None = None,
        z_terms: np.ndarray | None = None,
        neighbours: np.ndarray | None = None,
        neighbour_flags: np.ndarray | None = None,
        feasibility_tolerance: float = 1e-6,
        xy_drift: np.ndarray | None = None,
        z_drift: np.ndarray | None = None,
        clearance_motion: np.ndarray | None = None,
        safety_horizon: int | None = None,
        substeps: int = 1,
        workspace_bounds: np.ndarray | None = None,
        tag: tuple[int, str] | None = None,
        hazard_order: str = "earliest",
    ) -> None:
        self.tag = tag
        if hazard_order not in HAZARD_ORDERS:
            raise ValueError(f"hazard_order must be one of {HAZARD_ORDERS}, got {hazard_order!r}")
        self.hazard_order = hazard_order
        self.model = model
        self.dt = float(dt)
        self.horizon = int(horizon)
        self.safety_horizon = max(self.horizon, int(safety_horizon or 0))
        self.substeps = int(substeps)
        if self.substeps < 0:
            raise ValueError(f"substeps must be >= 0, got {substeps}")
        wsb = np.array(
            workspace_bounds if workspace_bounds is not None else [-np.inf, np.inf] * 3,
            dtype=float,
        ).reshape(6)
        self.workspace_bounds = np.clip(wsb, -UNBOUNDED_SIDE, UNBOUNDED_SIDE)
        self.control_horizon = int(control_horizon)
        self.n_x = model.n_x
        self.n_u = model.n_u
        self.free = np.asarray(free, dtype=np.int64)
        self.x0 = np.ascontiguousarray(x0, dtype=float)
        self.ref = np.ascontiguousarray(ref, dtype=float)
        self.ufix = np.ascontiguousarray(ufix, dtype=float).reshape(self.control_horizon, self.n_u)
        self.weights = np.ascontiguousarray(weights, dtype=float)
        self.mp = model.parameter_vector(self.dt)
        self.term_params = np.ascontiguousarray(term_params, dtype=float)
        self.kind_table = tuple(kind_table)
        n = len(clearance_kinds)
        self.clearance_kinds = np.asarray(clearance_kinds, dtype=np.int64).reshape(n)
        self.clearance_params = _rows(clearance_params, n, Obstacle.PARAM_WIDTH)
        if clearance_flags is not None and np.shape(clearance_flags)[-1:] == (2,):
            # (on, required): a non-convex obstacle (the Lipschitz bound alone)
            clearance_flags = np.column_stack([clearance_flags, np.zeros(len(clearance_flags))])
        self.clearance_flags = _rows(clearance_flags, n, 3)
        self.clearance_motion = _rows(clearance_motion, n, 6)
        xy = _rows(xy_terms, None, 3)
        dxy = _rows(xy_drift, len(xy), 2)
        self.oxy = np.column_stack([np.ones(len(xy)), xy, dxy]) if len(xy) else np.zeros((0, 6))
        zt = _rows(z_terms, None, 2)
        dz = _rows(z_drift, len(zt), 1)
        self.oz = np.column_stack([np.ones(len(zt)), zt, dz]) if len(zt) else np.zeros((0, 4))
        width = 3 * (self.safety_horizon + 1)
        if neighbours is None or len(neighbours) == 0:
            self.nbp = np.zeros((0, width))
            self.nbf = np.zeros((0, 3))
        else:
            nb = np.asarray(neighbours, dtype=float)
            self.nbp = np.ascontiguousarray(nb.reshape(nb.shape[0], width))
            self.nbf = _rows(neighbour_flags, nb.shape[0], 3)
        self.feasibility_tolerance = float(feasibility_tolerance)
        if self.ref.shape != (self.horizon + 1, 4):
            raise ValueError(f"ref must have shape ({self.horizon + 1}, 4), got {self.ref.shape}")
        self.n_rows = row_count(model, self.safety_horizon, n, len(self.nbp), self.substeps)
        self._pa: tuple | None = None

    # --- sizes -------------------------------------------------------------------------
    @property
    def n_free(self) -> int:
        """Number of decision variables N_m * len(free)."""
        return self.control_horizon * len(self.free)

    @property
    def kernels(self) -> CompiledKernels:
        """The compiled numba kernels of this problem's model and kind table."""
        k = numba_kernels(type(self.model), self.kind_table)
        return dataclasses.replace(k, member_eval=k.member_eval_full) if _EVERY_ROW[0] else k

    def numba_args(self) -> tuple:
        """The argument tuple ``pa`` of :func:`swarmpc.framework.core.kernel.member_eval`."""
        if self._pa is None:
            x0, ref, *rest = self._kernel_args()
            self._pa = (
                x0,
                self.ufix,
                self.free,
                ref,
                *rest,
                np.zeros((self.safety_horizon + 1, self.n_x)),
                np.zeros(self.n_rows + 1),  # the rows, and the search's sum (kernel SUM_ROWS)
                np.zeros(max(self.substeps, 1) + 1),
                np.zeros((self.control_horizon, self.n_u)),
                np.zeros(self.n_x),
                *self._neighbour_index(),
            )
        return self._pa

    def _neighbour_index(self) -> tuple:
        """The search's index of the neighbour plans (kernel ``near_separation_rows``): at
        each step the plane is cut into strips of y of width ``w`` (m, the largest ``reach``)
        from the smallest y ``y0`` (N_s + 1,) and the neighbours are sorted by strip, then x:
        ``order`` (N_s + 1, n_nb) the neighbours, ``xs`` their x (m), ``start``
        (N_s + 1, n_strips + 1) where each strip begins; ``reach`` (N_s + 1,) the largest
        required separation + the largest step length of any neighbour plan from that step +
        SKIP_SLACK_M (m); the first separation row, and scratch for the violated rows'
        indices and values (n_nb (N_s - delay),)."""
        ns, n = self.safety_horizon, len(self.nbp)
        q = self.nbp.reshape(n, self.nbp.shape[1] // 3, 3)[:, : ns + 1]
        reach = np.zeros(ns + 1)
        if n:
            hop = np.linalg.norm(np.diff(q, axis=1), axis=2)  # (n_nb, N_s)
            reach[:ns] = float(np.max(self.nbf[:, 2])) + hop.max(axis=0) + _k.SKIP_SLACK_M
        # one strip (a search by x alone) for few neighbours: cheaper than three searches
        # (at least 1 m: a width, never zero)
        w = max(float(reach.max()), 1.0) if n >= STRIPS_FROM_NEIGHBOURS else np.inf
        x = q[:, :, 0].T  # (N_s + 1, n_nb)
        y = q[:, :, 1].T
        y0 = y.min(axis=1) if n else np.zeros(ns + 1)
        strip = np.floor((y - y0[:, None]) / w).astype(np.int64)  # all 0 for w = inf
        n_strips = int(strip.max()) + 1 if n else 1
        order = np.lexsort((x, strip), axis=1) if n else np.zeros((ns + 1, 0), dtype=np.int64)
        xs = np.take_along_axis(x, order, axis=1)
        ks = np.take_along_axis(strip, order, axis=1)
        # start[s, k]: how many of step s's plans lie in the strips before k
        flat = (ks + np.arange(ns + 1)[:, None] * n_strips).ravel()
        counts = np.bincount(flat, minlength=(ns + 1) * n_strips).reshape(ns + 1, n_strips)
        start = np.zeros((ns + 1, n_strips + 1), dtype=np.int64)
        start[:, 1:] = np.cumsum(counts, axis=1)
        # the separation block's first row and length (the layout of problem_kernel)
        steps = max(ns - self.model.position_delay_steps, 0)
        first = ns * self.model.n_constraint_rows
        first += len(self.clearance_kinds) * max(self.substeps, 1) * steps
        block = n * steps
        scratch = (np.zeros(block, dtype=np.int64), np.zeros(block))
        return (
            np.ascontiguousarray(order, dtype=np.int64),
            np.ascontiguousarray(xs),
            start,
            np.ascontiguousarray(y0),
            w,
            reach,
            first,
            *scratch,
        )

    def _kernel_args(self) -> tuple:
        """Parameters of :func:`swarmpc.framework.core.kernel.problem_kernel` after ``U``."""
        return (
            self.x0,
            self.ref,
            self.horizon,
            self.safety_horizon,
            self.control_horizon,
            self.substeps,
            self.weights,
            self.mp,
            self.oxy,
            self.oz,
            self.clearance_kinds,
            self.clearance_params,
            self.clearance_flags,
            self.clearance_motion,
            self.nbp,
            self.nbf,
            self.term_params,
            self.workspace_bounds,
        )

    # --- numeric evaluation (the shared definition) -----------------------------------
    def evaluate(self, U: np.ndarray) -> Evaluation:
        """Cost, rows and violation of the control sequence ``U`` (N_m, n_u)."""
        U = np.ascontiguousarray(U, dtype=float).reshape(self.control_horizon, self.n_u)
        traj = np.zeros((self.safety_horizon + 1, self.n_x))
        g = np.zeros(self.n_rows)
        if not np.all(np.isfinite(U)):
            return Evaluation(
                np.inf, np.inf, np.inf, np.full(self.n_rows, np.inf), np.inf, False, traj * np.nan
            )
        jxy, jz = self.kernels.kernel(
            U, *self._kernel_args(), traj, g, np.zeros(max(self.substeps, 1) + 1)
        )
        viol = float(np.sum(np.maximum(g, 0.0)))
        return Evaluation(
            cost=float(jxy + jz),
            cost_xy=float(jxy),
            cost_z=float(jz),
            rows=g,
            violation=viol,
            feasible=viol <= self.feasibility_tolerance,
            trajectory=traj,
        )

    def fixed_cost(self, ev: Evaluation) -> float:
        """The part of ``ev``'s cost that the free controls cannot change.

        A semi-decoupled subproblem frees the controls of one cost part only (eqs. 21-22):
        the xy subproblem leaves J_z to the fixed altitude commands, the z subproblem J_xy to
        the fixed xy commands; a coupled problem fixes nothing (0). The same for every plan of
        the problem (the semi-decoupled model moves z by the z commands only, and x, y by the
        xy commands only).
        """
        parts = {control_parts(type(self.model))[int(i)] for i in self.free}
        if parts == {0}:
            return float(ev.cost_z)
        if parts == {1}:
            return float(ev.cost_xy)
        return 0.0

    #: row groups of :meth:`row_groups`, in the order :meth:`hazard_key` ranks them
    ROW_GROUPS = ("obstacle", "separation", "model")

    def _row_layout(self) -> tuple[np.ndarray, np.ndarray]:
        """(step, group) of every constraint row, in the layout of
        :func:`swarmpc.framework.core.kernel.problem_kernel` (computed once)."""
        layout = getattr(self, "_layout", None)
        if layout is None or len(layout[0]) != self.n_rows:
            ns, d = self.safety_horizon, self.model.position_delay_steps
            seg = np.arange(d, ns) + 1
            parts = [(np.repeat(np.arange(ns) + 1, self.model.n_constraint_rows), 2)]
            parts += [(np.repeat(seg, max(self.substeps, 1)), 0)] * len(self.clearance_kinds)
            parts += [(seg, 1)] * len(self.nbp)
            parts.append((np.repeat(np.arange(d + 1, ns + 1), 6), 0))
            steps = np.concatenate([p for p, _ in parts]).astype(np.int64)
            groups = np.concatenate([np.full(len(p), g, dtype=np.int64) for p, g in parts])
            layout = self._layout = (steps, groups)
        return layout

    def row_steps(self) -> np.ndarray:
        """The prediction step each constraint row belongs to, shape (n_rows,) (int): eq. 5
        rows of step s -> s + 1 and the clearance / separation rows along that step give s + 1,
        a workspace row at sample s gives s (the layout of
        :func:`swarmpc.framework.core.kernel.problem_kernel`)."""
        return self._row_layout()[0]

    def row_groups(self) -> np.ndarray:
        """The group of each constraint row, shape (n_rows,) (int, index into
        :attr:`ROW_GROUPS`): 0 obstacle clearance and workspace rows (a fixed world),
        1 separation rows (neighbour plans, possibly stale), 2 eq. 5 model rows."""
        return self._row_layout()[1]

    def hazard_key(self, ev: Evaluation) -> tuple[float, ...]:
        """Order of plans that break hard rows (smaller is safer; docs/safety.md, "Which
        plan when none is certified").

        ``hazard_order = "earliest"`` (default): first the earliest violated step of the
        obstacle, workspace and separation rows together, later is safer (more samples left
        to re-plan before any hazard); ties, and ``"obstacles_first"`` throughout, go per
        group of :attr:`ROW_GROUPS` in turn (obstacles and workspace first, then separation,
        then the model rows): the first violated step, later is safer, then that group's
        summed violation. Under ``"obstacles_first"`` a plan whose obstacle rows hold thus
        always ranks before one that enters an obstacle's required clearance, whatever its
        separation rows do, however soon.

        Returns
        -------
        tuple of float
            Compared lexicographically; 7 entries (``"earliest"``) or 6.
        """
        bad = ev.rows > self.feasibility_tolerance
        steps, groups = self.row_steps(), self.row_groups()
        key: list[float] = []
        firsts: list[int] = []
        for g in range(len(self.ROW_GROUPS)):
            sel = bad & (groups == g)
            first = int(steps[sel].min()) if np.any(sel) else self.safety_horizon + 1
            firsts.append(first)
            key += [-float(first), float(np.sum(ev.rows[sel]))]
        if self.hazard_order == "earliest":
            # the first violated step of the groups before the model rows (obstacle and
            # workspace, separation) together
            return (-float(min(firsts[: self.ROW_GROUPS.index("model")])), *key)
        return tuple(key)

    def full_controls(self, x: np.ndarray) -> np.ndarray:
        """Control sequence (N_m, n_u) from free decision variables ``x`` (n_free,)."""
        U = self.ufix.copy()
        U[:, self.free] = np.asarray(x, dtype=float).reshape(self.control_horizon, len(self.free))
        return U

    def free_part(self, U: np.ndarray) -> np.ndarray:
        """Free decision variables (n_free,) of a control sequence (N_m, n_u)."""
        return np.asarray(U, dtype=float)[:, self.free].reshape(-1).copy()

    def decode(self, z: np.ndarray) -> np.ndarray:
        """Control sequence from normalised coordinates ``z`` (n_free,) in [0, 1]."""
        U = np.zeros((self.control_horizon, self.n_u))
        self.kernels.decode(
            np.ascontiguousarray(z, dtype=float),
            self.x0,
            self.ufix,
            self.free,
            self.control_horizon,
            self.mp,
            U,
            np.zeros(self.n_x),
        )
        return U

    def encode(self, U: np.ndarray) -> np.ndarray:
        """Normalised coordinates (n_free,) of a control sequence (clipped to the box)."""
        z = np.zeros(self.n_free)
        self.kernels.encode(
            np.ascontiguousarray(U, dtype=float),
            self.x0,
            self.free,
            self.control_horizon,
            self.mp,
            z,
            np.zeros(self.n_x),
        )
        return z

    def hold_plan(self) -> np.ndarray:
        """Hold-the-current-state control sequence with this problem's fixed controls."""
        U = self.ufix.copy()
        hold = self.model.hold_control(self.x0)
        U[:, self.free] = hold[self.free]
        return U

    # --- symbolic structure -------------------------------------------------------------
    def structure_key(self) -> tuple:
        """What a symbolic solver is built for: model, horizons, free controls, row layout."""
        return (
            type(self.model),
            self.kind_table,
            self.horizon,
            self.safety_horizon,
            self.substeps,
            self.control_horizon,
            tuple(int(i) for i in self.free),
            tuple(int(k) for k in self.clearance_kinds),
            len(self.oxy),
            len(self.oz),
            len(self.nbp),
        )

    def parameter_vector(self) -> np.ndarray:
        """All numeric parameters, flattened row-major in the order of :func:`symbolic_problem`."""
        parts = [
            self.x0,
            self.ufix,
            self.ref,
            self.weights,
            self.mp,
            self.oxy,
            self.oz,
            self.clearance_params,
            self.clearance_flags,
            self.clearance_motion,
            self.nbp,
            self.nbf,
            self.term_params,
            self.workspace_bounds,
        ]
        return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])


def _rows(a: np.ndarray | None, n: int | None, width: int) -> np.ndarray:
    if a is None:
        return np.zeros((0 if n is None else n, width))
    out = np.ascontiguousarray(a, dtype=float)
    if out.size == 0:
        return np.zeros((0 if n is None else n, width))
    return out.reshape(-1, width)


@dataclasses.dataclass(frozen=True)
class SymbolicProblem:
    """CasADi form of a problem structure: decision ``x``, parameters ``p``, objective,
    rows ``g <= 0`` (all SX), and the cost parts."""

    x: Any
    p: Any
    f: Any
    f_xy: Any
    f_z: Any
    g: Any
    n_rows: int


_SYMBOLIC: dict[tuple, SymbolicProblem] = {}


_CLEARANCE_FUNCTIONS: dict[tuple, Any] = {}


def _traced_clearance_rows(
    model_cls: type[MotionModel], kind_table: Sequence[type[Obstacle]], g_ns: dict[str, Any]
) -> Callable[..., int]:
    """The CasADi binding of :func:`swarmpc.framework.core.kernel.obstacle_clearance_rows`.

    The kernel function is traced once on SX symbols per (model, obstacle kind, N_s, M) into
    a ``casadi.Function``; each obstacle of a problem then calls it on its own symbols, which
    CasADi expands in C++ into the same expression the kernel would have traced element by
    element in Python (measured on a 64-obstacle forest structure: the whole trace went from
    9-17 s to 1.2 s; ``benchmarks/ipopt_build.py``; the expression and its values are
    unchanged).
    """
    ca = require("casadi")
    rows_fn = specialise(_k.obstacle_clearance_rows, "casadi", g_ns)
    nx = len(model_cls.state_names)
    width = Obstacle.PARAM_WIDTH

    def bound(kind, prm, flags, motion, traj, Ns, M, fw, g, r):
        key = (model_cls, kind_table[kind], int(Ns), int(M))
        with _LOCK:
            fn = _CLEARANCE_FUNCTIONS.get(key)
        if fn is None:
            t_sym = ca.SX.sym("traj", Ns + 1, nx)
            p_sym = ca.SX.sym("prm", width)
            f_sym = ca.SX.sym("flags", 3)
            m_sym = ca.SX.sym("motion", 6)
            n = (Ns - model_cls.position_delay_steps) * max(M, 1)
            out = ca.SX.zeros(max(n, 0), 1)
            rows_fn(kind, p_sym, f_sym, m_sym, t_sym, Ns, M, [0.0] * (max(M, 1) + 1), out, 0)
            fn = ca.Function("clearance_rows", [t_sym, p_sym, f_sym, m_sym], [out])
            with _LOCK:
                _CLEARANCE_FUNCTIONS[key] = fn
        n = fn.size1_out(0)
        if n:
            g[r : r + n] = fn(traj, prm.T, flags.T, motion.T)
        return r + n

    return bound


def symbolic_problem(problem: MPCProblem, *, traced_blocks: bool = True) -> SymbolicProblem:
    """The CasADi SX expression of ``problem``'s structure (cached per structure key).

    The same kernel source as the numeric path, evaluated on SX symbols; every number that
    changes from one time step to the next is a parameter.

    Parameters
    ----------
    problem
        The problem whose structure is traced.
    traced_blocks
        True (default): each obstacle's clearance rows come from one ``casadi.Function``
        traced once per obstacle kind and horizon (:func:`_traced_clearance_rows`). False:
        the whole kernel is traced element by element in Python (the same expression, built
        again and not cached; for tests and ``benchmarks/ipopt_build.py``).
    """
    key = problem.structure_key()
    with _LOCK:
        if traced_blocks and key in _SYMBOLIC:
            return _SYMBOLIC[key]

    ca = require("casadi")
    model_cls = type(problem.model)
    g_ns = _model_globals(model_cls, "casadi")
    sdfs = [specialise(k.sdf, "casadi") for k in problem.kind_table]
    g_ns["sdf_dispatch"] = lambda kind, px, py, pz, prm: sdfs[kind](px, py, pz, prm)
    g_ns["wrap_angle"] = specialise(_k.wrap_angle, "casadi")
    g_ns["safe_inv"] = specialise(_k.safe_inv, "casadi")
    g_ns["segment_separation"] = specialise(_k.segment_separation, "casadi")
    g_ns["separation_row"] = specialise(_k.separation_row, "casadi", g_ns)
    g_ns["workspace_rows"] = specialise(_k.workspace_rows, "casadi", g_ns)
    g_ns["obstacle_clearance_rows"] = (
        _traced_clearance_rows(model_cls, problem.kind_table, g_ns)
        if traced_blocks
        else specialise(_k.obstacle_clearance_rows, "casadi", g_ns)
    )
    kern = specialise(_k.problem_kernel, "casadi", g_ns)

    Np, Nm, nu, nx = problem.horizon, problem.control_horizon, problem.n_u, problem.n_x
    Ns, M = problem.safety_horizon, problem.substeps
    free = [int(i) for i in problem.free]
    shapes = [
        ("x0", (nx,)),
        ("ufix", (Nm, nu)),
        ("ref", (Np + 1, 4)),
        ("wts", problem.weights.shape),
        ("mp", problem.mp.shape),
        ("oxy", problem.oxy.shape),
        ("oz", problem.oz.shape),
        ("oc", problem.clearance_params.shape),
        ("ocm", problem.clearance_flags.shape),
        ("ocv", problem.clearance_motion.shape),
        ("nbp", problem.nbp.shape),
        ("nbf", problem.nbf.shape),
        ("tp", problem.term_params.shape),
        ("wsb", problem.workspace_bounds.shape),
    ]
    total = sum(int(np.prod(s)) for _, s in shapes)
    p = ca.SX.sym("p", total)
    mats: dict[str, Any] = {}
    off = 0
    for name, shape in shapes:
        size = int(np.prod(shape))
        rows = shape[0] if len(shape) == 2 else size
        cols = shape[1] if len(shape) == 2 else 1
        # row-major block of p (one reshape: no per-element SX indexing in Python)
        mats[name] = ca.reshape(p[off : off + size], cols, rows).T
        off += size
    x = ca.SX.sym("u", Nm * len(free))
    U = ca.SX.zeros(Nm, nu)
    for s in range(Nm):
        for i in range(nu):
            U[s, i] = mats["ufix"][s, i]
        for f, i in enumerate(free):
            U[s, i] = x[s * len(free) + f]
    traj = ca.SX.zeros(Ns + 1, nx)
    g = ca.SX.zeros(problem.n_rows, 1)
    kinds = tuple(int(k) for k in problem.clearance_kinds)
    jxy, jz = kern(
        U,
        mats["x0"],
        mats["ref"],
        Np,
        Ns,
        Nm,
        M,
        mats["wts"],
        mats["mp"],
        mats["oxy"],
        mats["oz"],
        kinds,
        mats["oc"],
        mats["ocm"],
        mats["ocv"],
        mats["nbp"],
        mats["nbf"],
        mats["tp"],
        mats["wsb"],
        traj,
        g,
        [0.0] * (max(M, 1) + 1),
    )
    sym = SymbolicProblem(x=x, p=p, f=jxy + jz, f_xy=jxy, f_z=jz, g=g, n_rows=problem.n_rows)
    if traced_blocks:
        with _LOCK:
            _SYMBOLIC[key] = sym
    return sym


#: smallest capacity of the soft-term and neighbour blocks of :func:`padded` (a run then
#: builds one IPOPT instance per clearance capacity and horizon instead of one per combination
#: of 0, 1, 2 or 4 active terms: measured on the 6-UAV forest course, 25 -> 6 instances in the
#: first 10 s, each 3-6 s to build)
MIN_TERM_CAPACITY = 4


def _bucket(n: int, floor: int = 0) -> int:
    """Capacity bucket for ``n`` rows: 0, 1, 2, 4, 8, ..., at least ``floor`` (few symbolic
    structures)."""
    n = max(int(n), int(floor))
    return 0 if n <= 0 else 1 << (n - 1).bit_length()


def padded(problem: MPCProblem) -> MPCProblem:
    """An equivalent problem whose row counts are rounded up to capacity buckets.

    Padded rows are switched off (their flags are 0): cost, violation and feasibility are
    those of ``problem`` for every control sequence, while the symbolic structure (and so
    the IPOPT instance built for it) is shared by many time steps.
    """
    kinds = problem.clearance_kinds
    order = np.argsort(kinds, kind="stable")
    new_kinds: list[int] = []
    params, flags, motion = [], [], []
    for kind in sorted(set(int(k) for k in kinds)):
        idx = [int(i) for i in order if kinds[i] == kind]
        cap = _bucket(len(idx))
        for i in idx:
            new_kinds.append(kind)
            params.append(problem.clearance_params[i])
            flags.append(problem.clearance_flags[i])
            motion.append(problem.clearance_motion[i])
        for _ in range(cap - len(idx)):
            new_kinds.append(kind)
            params.append(problem.clearance_params[idx[0]])
            flags.append(np.array([0.0, 0.0, 0.0]))
            motion.append(np.zeros(6))
    n_xy, n_z, n_nb = len(problem.oxy), len(problem.oz), len(problem.nbp)
    cap_xy, cap_z = _bucket(n_xy, MIN_TERM_CAPACITY), _bucket(n_z, MIN_TERM_CAPACITY)
    cap_nb = _bucket(n_nb, MIN_TERM_CAPACITY)
    pad_xy = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0], (cap_xy - n_xy, 1))
    oxy = np.vstack([problem.oxy, pad_xy])
    oz = np.vstack([problem.oz, np.zeros((cap_z - n_z, 4))])
    far = np.full((cap_nb - n_nb, problem.nbp.shape[1]), 1.0e6)
    nbp = np.vstack([problem.nbp, far])
    nbf = np.vstack([problem.nbf, np.zeros((cap_nb - n_nb, 3))])
    out = MPCProblem.__new__(MPCProblem)
    out.__dict__.update(problem.__dict__)
    out.clearance_kinds = np.asarray(new_kinds, dtype=np.int64)
    out.clearance_params = np.asarray(params, dtype=float).reshape(-1, Obstacle.PARAM_WIDTH)
    out.clearance_flags = np.asarray(flags, dtype=float).reshape(-1, 3)
    out.clearance_motion = np.asarray(motion, dtype=float).reshape(-1, 6)
    out.oxy, out.oz, out.nbp, out.nbf = oxy, oz, nbp, nbf
    out.n_rows = row_count(
        problem.model, problem.safety_horizon, len(new_kinds), len(nbp), problem.substeps
    )
    out._pa = None
    return out

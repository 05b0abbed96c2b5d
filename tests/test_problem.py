"""The one problem definition: numba and CasADi agree term by term; decoding respects eq. 5."""

from __future__ import annotations

import numpy as np
import pytest

casadi = pytest.importorskip("casadi")

from swarmpc.framework.core.problem import MPCProblem, padded, symbolic_problem  # noqa: E402
from swarmpc.framework.core.settings import MPCSettings  # noqa: E402
from swarmpc.models.semi_decoupled import SemiDecoupledModel  # noqa: E402
from swarmpc.obstacles.cylinder import Cylinder  # noqa: E402
from swarmpc.obstacles.hemisphere import Hemisphere  # noqa: E402
from swarmpc.obstacles.sphere import Sphere  # noqa: E402

MODEL = SemiDecoupledModel()
S = MPCSettings()
W = np.array([*S.q_xy, S.q_z, *S.q_xy_terminal, S.q_z_terminal, *S.r_xy, S.r_z])
TP = np.array([S.r_obs_xy, S.protection_radius, S.barrier_epsilon, S.r_uav_xy, S.r_uav_z])
KINDS = (Cylinder, Hemisphere, Sphere)
OBS = (
    Cylinder(name="c", x=60.0, y=5.0, radius=20.0, height=30.0),
    Cylinder(name="t", x=30.0, y=-60.0, radius=15.0, height=float("inf")),
    Hemisphere(name="h", x=40.0, y=40.0, z=0.0, radius=25.0),
    Sphere(name="s", x=70.0, y=-20.0, z=40.0, radius=20.0),
)


def make_problem(
    rng,
    *,
    xy=False,
    z=False,
    nb=False,
    clear=False,
    moving=False,
    free=(0, 1, 2),
    horizon=6,
    safety_horizon=None,
    substeps=4,
    required=2.0,
    swarm=0,
    swarm_spread=60.0,
):
    x0 = np.array([0.0, 0.0, 10.0, np.radians(90) + rng.normal(0, 0.2), 12.0, rng.normal()])
    ref = np.column_stack(
        [
            np.linspace(2, 32, horizon + 1),
            rng.normal(0, 3, horizon + 1),
            np.full(horizon + 1, 14.0),
            np.full(horizon + 1, np.radians(95)),
        ]
    )
    kw = {}
    if xy:
        kw["xy_terms"] = np.array([[60.0, 5.0, 20.0], [40.0, 40.0, 21.0]])
    if z:
        kw["z_terms"] = np.array([[32.0, 0.25], [12.48, 0.144]])
    if nb:
        ns = max(horizon, safety_horizon or 0)
        kw["neighbours"] = rng.normal(0, 4, (2, ns + 1, 3)) + np.array([10.0, 3.0, 12.0])
        kw["neighbour_flags"] = np.array([[1.0, 1.0, 4.0], [1.0, 1.0, 3.0]])
    if swarm:  # neighbours flying past over +-swarm_spread m, terms on for a few
        ns = max(horizon, safety_horizon or 0)
        start = rng.uniform(-swarm_spread, swarm_spread, (swarm, 1, 3)) * [1.0, 1.0, 0.1]
        start += [10.0, 0.0, 12.0]
        vel = rng.normal(0, 4, (swarm, 1, 3)) * [1.0, 1.0, 0.2] + [0.0, 5.0, 0.0]
        kw["neighbours"] = start + vel * np.arange(ns + 1)[None, :, None]
        kw["neighbour_flags"] = np.column_stack(
            [rng.random(swarm) < 0.2, rng.random(swarm) < 0.9, rng.uniform(3.0, 6.0, swarm)]
        ).astype(float)
    if clear:
        kw["clearance_kinds"] = [KINDS.index(type(o)) for o in OBS]
        kw["clearance_params"] = np.array([o.parameter_row() for o in OBS])
        kw["clearance_flags"] = np.array([[1.0, required, float(o.convex)] for o in OBS])
    if moving:  # obstacles with a constant velocity: displacement at k and per step
        kw["xy_drift"] = rng.normal(0, 2, (2, 2))
        kw["z_drift"] = rng.normal(0, 1, 2)
        kw["clearance_motion"] = rng.normal(0, 3, (len(OBS), 6))
    return MPCProblem(
        model=MODEL,
        dt=0.5,
        x0=x0,
        ref=ref,
        horizon=horizon,
        control_horizon=3,
        free=free,
        ufix=np.tile(MODEL.hold_control(x0), (3, 1)),
        weights=W,
        term_params=TP,
        kind_table=KINDS,
        safety_horizon=safety_horizon,
        substeps=substeps,
        workspace_bounds=[-1e9, 1e9, -1e9, 1e9, 5.0, 40.0],
        **kw,
    )


def symbolic_eval(p, U):
    sym = symbolic_problem(p)
    F = casadi.Function("F", [sym.x, sym.p], [sym.f, sym.f_xy, sym.f_z, sym.g])
    f, fxy, fz, g = F(p.free_part(U), p.parameter_vector())
    return float(f), float(fxy), float(fz), np.array(g).ravel()


CASES = {
    "tracking": {},
    "obstacle_xy_terms": {"xy": True},
    "obstacle_z_terms": {"z": True},
    "uav_terms": {"nb": True},
    "clearance_rows": {"clear": True},
    "everything": {"xy": True, "z": True, "nb": True, "clear": True},
    "moving_obstacles": {"xy": True, "z": True, "clear": True, "moving": True},
    "safety_horizon": {"nb": True, "clear": True, "moving": True, "safety_horizon": 9},
    "sample_rows": {"clear": True, "substeps": 0},
    # steps near the obstacles (sub-step bounds) and far from them (the whole-step bound)
    "clearance_near_and_far": {"clear": True, "moving": True, "required": 45.0},
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("free", [(0, 1, 2), (0, 1), (2,)])
def test_numba_and_casadi_agree(case, free):
    rng = np.random.default_rng(len(case) + len(free))
    p = make_problem(rng, free=free, **CASES[case])
    for _ in range(5):
        U = p.decode(rng.uniform(size=p.n_free))
        ev = p.evaluate(U)
        f, fxy, fz, g = symbolic_eval(p, U)
        for a, b in ((ev.cost, f), (ev.cost_xy, fxy), (ev.cost_z, fz)):
            assert abs(a - b) <= 1e-9 * max(1.0, abs(a))
        np.testing.assert_allclose(ev.rows, g, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("case", ["clearance_rows", "sample_rows", "clearance_near_and_far"])
def test_traced_clearance_blocks_equal_the_element_wise_trace(case):
    """IPOPT's expression of the clearance rows (one CasADi Function per obstacle kind and
    horizon, called per obstacle) is the kernel traced element by element: same values."""
    rng = np.random.default_rng(7)
    p = make_problem(rng, **CASES[case])
    fast, slow = symbolic_problem(p), symbolic_problem(p, traced_blocks=False)
    args = [fast.x, fast.p]
    F = casadi.Function("F", args, [fast.f, fast.g])
    G = casadi.Function("G", [slow.x, slow.p], [slow.f, slow.g])
    for _ in range(5):
        x = p.free_part(p.decode(rng.uniform(size=p.n_free)))
        (f1, g1), (f2, g2) = F(x, p.parameter_vector()), G(x, p.parameter_vector())
        assert float(f1) == pytest.approx(float(f2), rel=1e-12)
        np.testing.assert_allclose(np.array(g1).ravel(), np.array(g2).ravel(), rtol=0, atol=1e-12)


def test_tracking_cost_against_hand_computation():
    rng = np.random.default_rng(3)
    p = make_problem(rng)
    U = p.hold_plan()
    ev = p.evaluate(U)
    # independent eq. 3 rollout and eqs. 10-11
    x = p.x0.copy()
    traj = [x.copy()]
    for s in range(p.horizon):
        u = U[min(s, 2)]
        x = np.array(
            [
                x[0] + x[2] * 0.5 * np.sin(x[3]),
                x[1] + x[2] * 0.5 * np.cos(x[3]),
                x[2] + (u[0] - x[2]) * 0.5 / 1.0,
                x[3] + (u[1] - x[3]) * 0.5 / 0.75,
                x[4] + x[5] * 0.5,
                x[5] + (u[2] - x[4]) * 0.5 / 1.0 - x[5] * 0.5 / 0.3,
            ]
        )
        traj.append(x.copy())
    traj = np.array(traj)
    np.testing.assert_allclose(ev.trajectory, traj, atol=1e-12)
    e = traj[:, [0, 1]] - p.ref[:, :2]
    ep = (traj[:, 3] - p.ref[:, 3] + np.pi) % (2 * np.pi) - np.pi
    ez = traj[:, 4] - p.ref[:, 2]
    jxy = np.sum(0.1 * e[:, 0] ** 2 + 0.1 * e[:, 1] ** 2 + 15 * ep**2) + np.sum(
        0.001 * U[:, 0] ** 2 + 0.001 * U[:, 1] ** 2
    )
    jz = np.sum(0.1 * ez**2) + np.sum(0.001 * U[:, 2] ** 2)
    assert ev.cost_xy == pytest.approx(jxy, rel=1e-12)
    assert ev.cost_z == pytest.approx(jz, rel=1e-12)


def test_obstacle_barrier_term_by_hand():
    """Eq. 14 for a bypassed cylinder: sum_s r^xy (d/R)^2 (N_p - s)/(d - R^p - R)."""
    rng = np.random.default_rng(4)
    p = make_problem(rng, xy=True)
    q = make_problem(np.random.default_rng(4))
    U = p.hold_plan()
    traj = p.evaluate(U).trajectory
    extra = 0.0
    for cx, cy, r in ((60.0, 5.0, 20.0), (40.0, 40.0, 21.0)):
        d = np.hypot(traj[:, 0] - cx, traj[:, 1] - cy)
        s = np.arange(p.horizon + 1)
        extra += np.sum(15 * (d / r) ** 2 * (p.horizon - s) / (d - 2 - r))
    assert p.evaluate(U).cost_xy - q.evaluate(U).cost_xy == pytest.approx(extra, rel=1e-6)


def test_barrier_never_rewards_penetration():
    rng = np.random.default_rng(5)
    p = make_problem(rng, xy=True)
    # move the first xy term's circle onto the UAV: inside is costlier than just outside
    p.oxy[0, 1:4] = [10.0, 0.0, 12.0]
    costs = []
    for r in (11.0, 12.0, 13.0, 20.0):
        p.oxy[0, 3] = r
        costs.append(p.evaluate(p.hold_plan()).cost_xy)
    assert all(np.isfinite(costs))
    assert costs == sorted(costs)


def test_decoded_controls_satisfy_eq5_within_the_control_horizon():
    rng = np.random.default_rng(6)
    p = make_problem(rng)
    for _ in range(200):
        U = p.decode(rng.uniform(size=p.n_free))
        rows = p.evaluate(U).rows[: 3 * MODEL.n_constraint_rows]
        assert rows.max() <= 1e-9


def test_padded_problem_is_the_same_problem():
    rng = np.random.default_rng(7)
    p = make_problem(rng, xy=True, z=True, nb=True, clear=True)
    q = padded(p)
    assert len(q.clearance_kinds) >= len(p.clearance_kinds)
    for _ in range(5):
        U = p.decode(rng.uniform(size=p.n_free))
        a, b = p.evaluate(U), q.evaluate(U)
        assert a.cost == pytest.approx(b.cost, rel=1e-12)
        assert a.violation == pytest.approx(b.violation, abs=1e-12)


def test_moving_obstacle_rows_are_the_static_sdf_at_the_displaced_point():
    """Clearance rows along step s -> s+1 = required - the certified lower bound of verify
    (continuous_checks.interval_bounds) of the sdf along the segment in the obstacle's frame,
    the
    obstacle displaced by d_k + s d (constant velocity), over the safety horizon; where the
    whole step's bound clears the requirement by the slack, that bound (and the sub-step
    bounds are never below it)."""
    from swarmpc.framework.analysis.continuous_checks import interval_bounds
    from swarmpc.framework.core.kernel import COARSE_SLACK_M

    n_coarse = n_steps = 0
    for required in (2.0, 45.0):  # far from every obstacle; near some of them
        rng = np.random.default_rng(11)
        p = make_problem(rng, clear=True, moving=True, safety_horizon=8, required=required)
        assert p.safety_horizon == 8 and p.substeps == 4
        U = p.decode(rng.uniform(size=p.n_free))
        ev = p.evaluate(U)
        pos = ev.trajectory[:, [0, 1, 4]]
        first = p.safety_horizon * MODEL.n_constraint_rows
        M = p.substeps
        grid = np.linspace(0.0, 1.0, M + 1)
        steps = np.arange(MODEL.position_delay_steps, p.safety_horizon)
        per_obstacle = len(steps) * M
        for j, o in enumerate(OBS):
            m = p.clearance_motion[j]
            rel = pos - (m[:3] + np.arange(len(pos))[:, None] * m[3:])
            expect = []
            for s in steps:
                a, b = rel[s], rel[s + 1]
                f = o.signed_distance(a + grid[:, None] * (b - a))
                seg = float(np.linalg.norm(b - a))
                low = interval_bounds(grid, f, seg, o.convex)
                coarse = 0.5 * (f[0] + f[-1] - seg)
                n_steps += 1
                if coarse >= required + COARSE_SLACK_M:
                    assert np.all(low >= coarse - 1e-9)
                    low = np.full(M, coarse)
                    n_coarse += 1
                expect.extend(required - low)
            got = ev.rows[first + j * per_obstacle : first + (j + 1) * per_obstacle]
            np.testing.assert_allclose(got, expect, atol=1e-9)
    assert 0 < n_coarse < n_steps  # both kinds of step were checked


SKIP_CASES = (
    "clearance_rows",
    "safety_horizon",
    "sample_rows",
    "clearance_near_and_far",
    "uav_terms",
    "everything",
    "swarm",
    "swarm_close",
)
CASES_SKIP = {
    **CASES,
    "swarm": {"swarm": 40, "clear": True, "safety_horizon": 12},
    # neighbours within +-15 m: separation rows broken in several strips of y
    "swarm_close": {"swarm": 40, "swarm_spread": 15.0, "safety_horizon": 12},
}


@pytest.mark.parametrize("case", SKIP_CASES)
def test_search_skipping_far_steps_scores_candidates_exactly_like_every_row(case):
    """The population search's evaluator skips the obstacle steps a carried lower bound of
    the signed distance already clears and the separation rows of neighbours far on an axis
    (kernel SKIP_FAR_STEPS; the plans indexed by strips of y, then x), and sums the violated
    rows as it computes them (SUM_ROWS); its cost and violation are bit for bit those of the
    evaluator over every row, on held and violating candidates (with swarm_close, many
    separation rows broken in several strips)."""
    rng = np.random.default_rng(5)
    n_violating = n_separation = 0
    for required in (0.5, 2.0, 20.0, 45.0):
        kw = {k: v for k, v in CASES_SKIP[case].items() if k != "required"}
        p = make_problem(rng, **kw, required=required)
        if case.startswith("swarm"):  # the neighbour index cuts the plane into strips of y
            assert p._neighbour_index()[2].shape[1] - 1 >= 3
        ker = p.kernels
        pa = p.numba_args()
        for _ in range(60):
            z = rng.uniform(size=p.n_free)
            c, v = ker.member_eval(z, pa)
            cf, vf = ker.member_eval_full(z, pa)
            assert (c, v) == (cf, vf)
            ev = p.evaluate(p.decode(z))  # the shared definition (numpy summation order)
            assert c == pytest.approx(ev.cost, rel=1e-12)
            assert v == pytest.approx(ev.violation, rel=1e-12, abs=1e-12)
            n_violating += v > 0.0
            broken = ev.rows[p.row_groups() == 1] > 0.0
            n_separation += int(broken.sum())
    assert n_violating > 20
    if case == "swarm_close":
        assert n_separation > 100


def test_skipped_steps_are_steps_whose_rows_all_hold():
    """Run the clearance rows with and without the skip (numpy backend, the same source):
    steps are skipped (rows -1) only where every row of the full computation holds with at
    least SKIP_SLACK_M, some steps are skipped and some are not, and the rows of the steps
    that are evaluated are unchanged."""
    from swarmpc.framework.core import kernel as K
    from swarmpc.framework.core.mathops import specialise
    from swarmpc.framework.core.problem import _model_globals

    g = _model_globals(SemiDecoupledModel, "numpy")
    g["sdf_dispatch"] = lambda kind, px, py, pz, prm: specialise(KINDS[kind].sdf, "numpy")(
        px, py, pz, prm
    )
    full = specialise(K.obstacle_clearance_rows, "numpy", g)
    skip = specialise(K.obstacle_clearance_rows, "numpy", {**g, "SKIP_FAR_STEPS": True})
    rng = np.random.default_rng(3)
    n_skipped = n_kept = 0
    for M in (0, 4):
        for required in (2.0, 20.0):
            p = make_problem(rng, clear=True, moving=True, safety_horizon=12, substeps=M)
            U = p.decode(rng.uniform(size=p.n_free))
            traj = p.evaluate(U).trajectory
            per_step = max(M, 1)
            n = (p.safety_horizon - MODEL.position_delay_steps) * per_step
            for j in range(len(OBS)):
                flags = np.array([1.0, required, float(OBS[j].convex)])
                args = (p.clearance_kinds[j], p.clearance_params[j], flags, p.clearance_motion[j])
                gf, gs = np.zeros(n), np.zeros(n)
                assert full(*args, traj, p.safety_horizon, M, np.zeros(per_step + 1), gf, 0) == n
                assert skip(*args, traj, p.safety_horizon, M, np.zeros(per_step + 1), gs, 0) == n
                for s0 in range(0, n, per_step):
                    rows_f, rows_s = gf[s0 : s0 + per_step], gs[s0 : s0 + per_step]
                    if np.all(rows_s == -1.0) and not np.all(rows_f == -1.0):
                        n_skipped += 1
                        assert np.all(rows_f <= -K.SKIP_SLACK_M)
                    else:
                        n_kept += 1
                        np.testing.assert_array_equal(rows_s, rows_f)
    assert n_skipped > 10 and n_kept > 10


def test_apcmpio_plans_the_same_with_every_row_scored():
    """The search's shortcuts change no plan: APCMPIO on a problem with a swarm of
    neighbours and obstacles returns the same controls, cost and violation when every row
    is scored (search_over_every_row)."""
    from swarmpc.framework.core.problem import search_over_every_row
    from swarmpc.solvers.pio_family import APCMPIO

    p = make_problem(np.random.default_rng(8), swarm=40, clear=True, safety_horizon=12)
    solver = APCMPIO()
    a = solver.solve(p, None, np.random.default_rng(1))
    with search_over_every_row():
        assert p.kernels.member_eval is p.kernels.member_eval_full
        b = solver.solve(p, None, np.random.default_rng(1))
    assert p.kernels.member_eval is not p.kernels.member_eval_full
    np.testing.assert_array_equal(a.U, b.U)
    assert (a.fun, a.violation, a.nfev) == (b.fun, b.violation, b.nfev)

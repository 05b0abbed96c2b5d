"""The per-UAV MPC problem at time k as scalar code: eqs. 9-22 and the hard constraints.

This module holds the one definition of the cost and the constraint rows. It is written over
:mod:`swarmpc.framework.core.mathops` and specialised twice (one problem definition, two
consumers): compiled by numba for the population solvers and evaluated on CasADi SX
symbols for IPOPT. The names ``model_step``, ``model_rows``, ``model_box``, ``sdf_dispatch``
and the layout constants below are re-bound per motion model and obstacle-kind table by
:mod:`swarmpc.framework.core.problem`.

Array layouts (n_* are row counts; everything SI, angles in rad):

``U`` (N_m, n_u)
    control sequence; step s >= N_m uses ``U[N_m - 1]`` (eq. 9, docs/paper_reading.md).
``x0`` (n_x,)
    state at time k.
``ref`` (N_p + 1, 4)
    desired x_d, y_d, z_d, psi_d at k + s (eq. 6; psi_d = leader yaw).
``Np``, ``Ns``, ``Nm``, ``M``
    prediction horizon of the cost (eq. 23), safety horizon of the hard rows (Ns >= Np,
    docs/safety.md), control horizon, sub-steps per step of the clearance rows.
``wts`` (8 + n_u,)
    Q^xy diagonal (3), Q^z, terminal Q^xy (3), terminal Q^z, R per control (eqs. 10-11).
``oxy`` (n_xy, 6)
    horizontal obstacle terms: on, c_x, c_y, R^xy (eqs. 12, 14, 17), and the centre's
    displacement per step (m) of a moving obstacle: the centre at step s is c + s (d_x, d_y).
``oz`` (n_z, 4)
    altitude obstacle terms: on, z target, weight (eqs. 13, 15, 18), and the target's
    displacement per step (m) of a moving obstacle.
``kinds`` (n_oc,), ``oc`` (n_oc, 8), ``ocm`` (n_oc, 3), ``ocv`` (n_oc, 6)
    clearance rows: obstacle kind code, its parameter row (its geometry at t = 0), (on,
    required clearance, convex obstacle), and its motion: displacement at time k (3) and per
    step (3) (m); the signed distance at step s is the sdf of ``p(s) - (d_k + s d)``
    (moving obstacles: a constant velocity known to the UAVs; zeros for static ones).
``nbp`` (n_nb, 3 (N_s + 1)), ``nbf`` (n_nb, 3)
    higher-priority UAV plans (x, y, z per step) and (term on, separation row on, required
    separation) (eqs. 19-20).
``tp`` (5,)
    r^xy, R^p, barrier epsilon, r_u^xy, r_u^z.
``wsb`` (6,)
    workspace bounds the positions must keep: x_min, x_max, y_min, y_max, z_min, z_max (m),
    already moved inwards by the required margin (+-1e9 for an unbounded side).
``traj`` (N_s + 1, n_x), ``g`` (n_rows,), ``fw`` (M + 1,)
    outputs and scratch: predicted states, constraint rows, signed distances along a step.
"""

from __future__ import annotations

from swarmpc.framework.core.geometry import NORM_EPS2
from swarmpc.framework.core.mathops import fabs, floor, fmax, fmin, lazy_branches, pi, select, sqrt

#: slack (m) beyond the required clearance above which a step's whole-segment Lipschitz bound
#: (f_0 + f_M - |segment|) / 2 stands for its M sub-step rows (problem_kernel): a row that uses
#: it holds with at least this slack, so a gradient solver never meets the switch on an
#: active row
COARSE_SLACK_M = 0.5

#: slack (m) by which a step's lower bound must clear the required clearance for the search
#: to skip its rows (:func:`obstacle_clearance_rows` with ``SKIP_FAR_STEPS``)
SKIP_SLACK_M = 1e-6

#: True only in the specialisation the population search evaluates its candidates with
#: (:func:`member_eval` via :func:`swarmpc.framework.core.problem.numba_kernels`): a step
#: that a carried lower bound of the signed distance already clears is written as held
#: (-1) without evaluating the obstacle, and only the neighbours near on every axis at a
#: step get their separation row (:func:`near_separation_rows`). The search sums only violated
#: rows, so its cost and violation are exactly those of the full rows;
#: :meth:`MPCProblem.evaluate`, the CasADi path and ``swarmpc verify`` always compute every
#: row.
SKIP_FAR_STEPS = False

#: True only in the search's specialisation (with SKIP_FAR_STEPS): the rows are not stored,
#: each violated row is added to the running sum in the scratch's last slot as it is
#: written (:func:`put_row`), in row order, the order :func:`add_violated` adds them in
SUM_ROWS = False

# --- re-bound per model / obstacle-kind table (placeholders for the numpy backend) --------
NX = 6
NU = 3
NROWS = 12
IX, IY, IZ, IPSI = 0, 1, 4, 3
U_PART = (0, 0, 1)  # 0: control enters the xy cost (R^xy), 1: the z cost (R^z)
DELAY = 1


def model_step(x, u, mp):  # pragma: no cover - re-bound
    raise NotImplementedError


def model_rows(x, xn, u, mp):  # pragma: no cover - re-bound
    raise NotImplementedError


def model_box(x, mp):  # pragma: no cover - re-bound
    raise NotImplementedError


def model_continue(x, u_last, x_last, mp):  # pragma: no cover - re-bound
    raise NotImplementedError


def sdf_dispatch(kind, px, py, pz, prm):  # pragma: no cover - re-bound
    raise NotImplementedError


# --- the definition ------------------------------------------------------------------------


def wrap_angle(a):
    """Angle error wrapped to [-pi, pi) (e_psi of eq. 7)."""
    return a - 2.0 * pi * floor((a + pi) / (2.0 * pi))


def safe_inv(gap, eps):
    """1/gap for gap > eps, continued linearly (C1) below: finite, and growing with
    penetration, so that the barriers of eqs. 12, 14, 17, 19, 20 never reward it."""
    return select(gap > eps, 1.0 / fmax(gap, eps), (2.0 * eps - gap) / (eps * eps))


def segment_separation(rx0, ry0, rz0, rx1, ry1, rz1):
    """Minimum distance (m) over a step between two UAVs that both move linearly: the
    relative position r0 -> r1 is a segment, its closest point to the origin is at
    s* = clip(-r0.d / |d|^2, 0, 1) with d = r1 - r0."""
    dx = rx1 - rx0
    dy = ry1 - ry0
    dz = rz1 - rz0
    dd = dx * dx + dy * dy + dz * dz + NORM_EPS2
    s = fmin(fmax(-(rx0 * dx + ry0 * dy + rz0 * dz) / dd, 0.0), 1.0)
    qx = rx0 + s * dx
    qy = ry0 + s * dy
    qz = rz0 + s * dz
    return sqrt(qx * qx + qy * qy + qz * qz + NORM_EPS2)


def separation_row(traj, nbp, nbf, j, s):
    """The separation row (g <= 0) of this UAV to neighbour plan ``j`` along step s -> s+1:
    the required separation less the closed-form minimum distance over the step
    (:func:`segment_separation`), -1 where the row is off."""
    rx0 = traj[s, IX] - nbp[j, 3 * s]
    ry0 = traj[s, IY] - nbp[j, 3 * s + 1]
    rz0 = traj[s, IZ] - nbp[j, 3 * s + 2]
    rx1 = traj[s + 1, IX] - nbp[j, 3 * s + 3]
    ry1 = traj[s + 1, IY] - nbp[j, 3 * s + 4]
    rz1 = traj[s + 1, IZ] - nbp[j, 3 * s + 5]
    d = segment_separation(rx0, ry0, rz0, rx1, ry1, rz1)
    return select(nbf[j, 1] > 0.5, nbf[j, 2] - d, -1.0)


def problem_kernel(
    U, x0, ref, Np, Ns, Nm, M, wts, mp, oxy, oz, kinds, oc, ocm, ocv, nbp, nbf, tp, wsb, traj, g, fw
):
    """Roll out eq. 9, write the constraint rows ``g <= 0`` and return (J_xy, J_z).

    J_xy is eq. 21 (tracking eq. 10 + obstacle xy terms eqs. 12, 14, 17 + UAV terms eq. 19),
    J_z is eq. 22 (tracking eq. 11 + obstacle z terms eqs. 13, 15, 18 + UAV terms eq. 20),
    both over the prediction horizon ``Np`` (eq. 23).

    The hard rows are evaluated over the safety horizon ``Ns >= Np``, the plan continued
    beyond N_p by the model's ``continuation`` of its last control (docs/safety.md): eq. 5
    per step (model); obstacle clearance along every step's segment from step DELAY on (a
    certified lower bound over ``M`` sub-steps, one row each); UAV separation along every
    step (closed form, :func:`segment_separation`); workspace bounds at the samples (a box:
    the extremes of a segment are at its ends). Positions up to step DELAY are fixed by the
    state at k. In the search's specialisation (SKIP_FAR_STEPS, SUM_ROWS) the rows are summed
    rather than stored and the kernel stops after the clearance rows: :func:`member_eval`
    adds the separation and workspace rows in their row order.
    """
    # prediction model, eq. 9 over N_p; then the model's safety continuation up to N_s
    for i in range(NX):
        traj[0, i] = x0[i]
    for s in range(Np):
        sm = s if s < Nm else Nm - 1
        nxt = model_step(traj[s, :], U[sm, :], mp)
        for i in range(NX):
            traj[s + 1, i] = nxt[i]
    for s in range(Np, Ns):
        uc = model_continue(traj[s, :], U[Nm - 1, :], traj[Np - 1, :], mp)
        nxt = model_step(traj[s, :], uc, mp)
        for i in range(NX):
            traj[s + 1, i] = nxt[i]

    jxy = 0.0
    jz = 0.0
    # tracking, eqs. 10-11 (stage s = 0 .. N_p - 1, terminal s = N_p)
    for s in range(Np + 1):
        o = 0 if s < Np else 4
        ex = traj[s, IX] - ref[s, 0]
        ey = traj[s, IY] - ref[s, 1]
        ep = wrap_angle(traj[s, IPSI] - ref[s, 3]) if IPSI >= 0 else 0.0  # no yaw: no term
        ez = traj[s, IZ] - ref[s, 2]
        jxy = jxy + wts[o] * ex * ex + wts[o + 1] * ey * ey + wts[o + 2] * ep * ep
        jz = jz + wts[o + 3] * ez * ez
    for s in range(Nm):
        for i in range(NU):
            term = wts[8 + i] * U[s, i] * U[s, i]
            if U_PART[i] == 0:
                jxy = jxy + term
            else:
                jz = jz + term

    # obstacle terms on the OXY plane, eqs. 12, 14, 17: r^xy (d/R^xy)^2 (N_p - s)/(d - R^p - R^xy)
    for j in range(oxy.shape[0]):
        on = oxy[j, 0] > 0.5
        for s in range(Np + 1):
            dx = traj[s, IX] - (oxy[j, 1] + s * oxy[j, 4])
            dy = traj[s, IY] - (oxy[j, 2] + s * oxy[j, 5])
            d = sqrt(dx * dx + dy * dy + NORM_EPS2)
            w = tp[0] * (d / oxy[j, 3]) * (d / oxy[j, 3])
            term = w * (Np - s) * safe_inv(d - tp[1] - oxy[j, 3], tp[2])
            jxy = jxy + select(on, term, 0.0)
    # obstacle terms on the OZ axis, eqs. 13, 15, 18: r^z (N_p - s)(z_target - z)^2
    for j in range(oz.shape[0]):
        on = oz[j, 0] > 0.5
        for s in range(Np + 1):
            dz = oz[j, 1] + s * oz[j, 3] - traj[s, IZ]
            jz = jz + select(on, oz[j, 2] * (Np - s) * dz * dz, 0.0)
    # UAV-UAV terms, eqs. 19-20, against the higher-priority UAVs' plans
    for j in range(nbp.shape[0]):
        on = nbf[j, 0] > 0.5
        if lazy_branches and not on:  # every term below would be select(on, ., 0.0) = 0
            continue
        for s in range(Np + 1):
            dx = traj[s, IX] - nbp[j, 3 * s]
            dy = traj[s, IY] - nbp[j, 3 * s + 1]
            dz = traj[s, IZ] - nbp[j, 3 * s + 2]
            dxy = sqrt(dx * dx + dy * dy + NORM_EPS2)
            jxy = jxy + select(on, tp[3] * (Np - s) * safe_inv(dxy, tp[2]), 0.0)
            jz = jz + select(on, tp[4] * (Np - s) * safe_inv(fabs(dz), tp[2]), 0.0)

    # hard constraints over the safety horizon: eq. 5 per step, clearance, separation, bounds
    r = 0
    for s in range(Np):
        sm = s if s < Nm else Nm - 1
        rows = model_rows(traj[s, :], traj[s + 1, :], U[sm, :], mp)
        for i in range(NROWS):
            put_row(g, r, rows[i])
            r += 1
    for s in range(Np, Ns):
        uc = model_continue(traj[s, :], U[Nm - 1, :], traj[Np - 1, :], mp)
        rows = model_rows(traj[s, :], traj[s + 1, :], uc, mp)
        for i in range(NROWS):
            put_row(g, r, rows[i])
            r += 1
    # obstacle clearance along each step (continuous, :func:`obstacle_clearance_rows`)
    for j in range(oc.shape[0]):
        r = obstacle_clearance_rows(kinds[j], oc[j, :], ocm[j, :], ocv[j, :], traj, Ns, M, fw, g, r)
    if SKIP_FAR_STEPS:  # the search adds the separation and workspace rows (member_eval)
        return jxy, jz
    for j in range(nbp.shape[0]):
        for s in range(DELAY, Ns):
            put_row(g, r, separation_row(traj, nbp, nbf, j, s))
            r += 1
    workspace_rows(traj, wsb, Ns, g, r)
    return jxy, jz


def workspace_rows(traj, wsb, Ns, g, r):
    """The workspace rows of the samples DELAY + 1 .. ``Ns`` (six per sample: x, y, z
    within ``wsb``), written from row ``r`` on (:func:`put_row`)."""
    for s in range(DELAY + 1, Ns + 1):
        put_row(g, r, wsb[0] - traj[s, IX])
        put_row(g, r + 1, traj[s, IX] - wsb[1])
        put_row(g, r + 2, wsb[2] - traj[s, IY])
        put_row(g, r + 3, traj[s, IY] - wsb[3])
        put_row(g, r + 4, wsb[4] - traj[s, IZ])
        put_row(g, r + 5, traj[s, IZ] - wsb[5])
        r += 6


def put_row(g, r, v):
    """Row ``r`` (g <= 0) is ``v``. With SUM_ROWS (the search) it is not stored: a violated
    row adds its value to the running sum in ``g[-1]`` (the search's scratch holds one slot
    more than the rows), which sums the violated rows in row order as
    :func:`add_violated` does, to the last bit, without storing and reading them again."""
    if SUM_ROWS:
        if v > 0.0:
            g[g.shape[0] - 1] += v
    else:
        g[r] = v


def obstacle_clearance_rows(kind, prm, flags, motion, traj, Ns, M, fw, g, r):
    """Clearance rows of one obstacle along every step from DELAY to ``Ns``, written to
    ``g[r:]``; returns the next free row (one row per sub-step, ``max(M, 1)`` per step).

    ``prm`` (8,) is the obstacle's parameter row, ``flags`` (3,) (on, required clearance,
    convex), ``motion`` (6,) its displacement at time k and per step (m). The segment
    p(s) -> p(s+1) (exactly the motion of eq. 3 between two samples) is taken in the
    obstacle's frame and cut into M sub-steps of length h with signed distances f_0 .. f_M;
    one row per sub-step (docs/safety.md): the signed distance is 1-Lipschitz, so on
    [m, m+1] it is at least (f_m + f_m+1 - h) / 2, and for a convex obstacle also at least
    the neighbouring sub-steps' secants extended over it, f_m + min(0, f_m - f_m-1) and
    f_m+1 + min(0, f_m+1 - f_m+2) (exact when sliding along a face); the same bound as the
    certificate of ``swarmpc verify``. A separate function so that the CasADi path traces it
    once per obstacle kind and horizon (:func:`swarmpc.framework.core.problem.symbolic_problem`).
    """
    on = flags[0] > 0.5
    convex = flags[2] > 0.5
    ax = traj[DELAY, IX] - (motion[0] + DELAY * motion[3])
    ay = traj[DELAY, IY] - (motion[1] + DELAY * motion[4])
    az = traj[DELAY, IZ] - (motion[2] + DELAY * motion[5])
    fw[0] = sdf_dispatch(kind, ax, ay, az, prm)
    # SKIP_FAR_STEPS: ``carried`` bounds the signed distance at the step's start from below
    # (exact after an evaluated step); on a step of length hs every point is at least
    # carried - hs from the surface (1-Lipschitz), every bound of the rows below is at least
    # that, so a step with carried - hs >= required + SKIP_SLACK_M holds all its rows
    carried = fw[0]
    fresh = True  # fw[0] is the signed distance at the step's start
    for s in range(DELAY, Ns):
        bx = traj[s + 1, IX] - (motion[0] + (s + 1) * motion[3])
        by = traj[s + 1, IY] - (motion[1] + (s + 1) * motion[4])
        bz = traj[s + 1, IZ] - (motion[2] + (s + 1) * motion[5])
        dx = bx - ax
        dy = by - ay
        dz = bz - az
        hs = sqrt(dx * dx + dy * dy + dz * dz + NORM_EPS2)
        if SKIP_FAR_STEPS and carried - hs >= flags[1] + SKIP_SLACK_M:
            for _m in range(M if M > 0 else 1):
                put_row(g, r, -1.0)
                r += 1
            carried = carried - hs
            fresh = False
            ax = bx
            ay = by
            az = bz
            continue
        if SKIP_FAR_STEPS and not fresh and M > 0:
            fw[0] = sdf_dispatch(kind, ax, ay, az, prm)
            fresh = True
        if M == 0:  # the paper's rows: clearance at the samples only
            fw[1] = sdf_dispatch(kind, bx, by, bz, prm)
            put_row(g, r, select(on, flags[1] - fw[1], -1.0))
            r += 1
            carried = fw[1]
        h = hs / (M if M > 0 else 1)
        if M > 0:
            fw[M] = sdf_dispatch(kind, bx, by, bz, prm)
        # the whole step's Lipschitz bound; where it clears the requirement by
        # COARSE_SLACK_M it is the row of every sub-step (never above the sub-step bounds,
        # so never less safe than verify's), and the compiled path skips the sub-steps
        coarse = 0.5 * (fw[0] + fw[M] - hs)
        far = coarse >= flags[1] + COARSE_SLACK_M
        if lazy_branches and far:
            for _m in range(M):
                put_row(g, r, select(on, flags[1] - coarse, -1.0))
                r += 1
        else:
            for m in range(1, M):
                t = m / M
                fw[m] = sdf_dispatch(kind, ax + t * dx, ay + t * dy, az + t * dz, prm)
            for m in range(M):
                lip = 0.5 * (fw[m] + fw[m + 1] - h)
                low = lip
                if m >= 1:
                    low = fmax(low, fw[m] + fmin(0.0, fw[m] - fw[m - 1]))
                if m + 2 <= M:
                    low = fmax(low, fw[m + 1] + fmin(0.0, fw[m + 1] - fw[m + 2]))
                low = select(far, coarse, select(convex, low, lip))
                put_row(g, r, select(on, flags[1] - low, -1.0))
                r += 1
        fw[0] = fw[M]  # (M = 0: fw[0] is not read)
        if M > 0:
            carried = fw[M]
        ax = bx
        ay = by
        az = bz
    return r


def decode(z, x0, ufix, free, Nm, mp, U, xw):
    """Map normalised decision variables z in [0, 1]^(N_m n_free) to controls ``U`` in place.

    Each free control of step s is placed in the state-dependent admissible box of the state
    predicted at step s (docs/paper_reading.md, constraints): feasible by construction for
    eq. 5 within the control horizon. Fixed controls are copied from ``ufix``.
    """
    for i in range(NX):
        xw[i] = x0[i]
    nf = free.shape[0]
    for s in range(Nm):
        box = model_box(xw, mp)
        for i in range(NU):
            U[s, i] = ufix[s, i]
        for f in range(nf):
            i = free[f]
            lo = box[2 * i]
            hi = box[2 * i + 1]
            U[s, i] = lo + z[s * nf + f] * (hi - lo)
        nxt = model_step(xw, U[s, :], mp)
        for i in range(NX):
            xw[i] = nxt[i]


def encode(U, x0, free, Nm, mp, z, xw):
    """Inverse of :func:`decode` (clipped to [0, 1]): normalised coordinates of ``U``."""
    for i in range(NX):
        xw[i] = x0[i]
    nf = free.shape[0]
    for s in range(Nm):
        box = model_box(xw, mp)
        for f in range(nf):
            i = free[f]
            lo = box[2 * i]
            hi = box[2 * i + 1]
            w = hi - lo
            t = 0.5 if w <= 1e-12 else (U[s, i] - lo) / w
            z[s * nf + f] = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        nxt = model_step(xw, U[s, :], mp)
        for i in range(NX):
            xw[i] = nxt[i]


def _first_at_least(a, lo, hi, v):
    """Index of the first entry of the ascending ``a[lo:hi]`` that is >= v (hi if none)."""
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


def near_separation_rows(traj, nbp, nbf, Ns, order, xs, start, y0, w, reach, r0, idx, val):
    """The search's separation rows (``SKIP_FAR_STEPS``): the violated rows of the block
    that starts at row ``r0`` of :func:`problem_kernel`'s layout (neighbour j, step s at
    ``r0 + j (Ns - DELAY) + s - DELAY``), as row indices ``idx[:k]`` in ascending order and
    their values ``val[:k]``; returns k. Only the neighbours whose x, y and z at step s lie
    within ``reach[s]`` + this step's length of the UAV's are evaluated
    (:func:`separation_row`).

    Exact: over the step the relative position moves by at most the two steps' lengths, so a
    neighbour farther on any axis than the largest required separation + both lengths (+
    SKIP_SLACK_M; ``reach[s]`` holds all but this UAV's own length) keeps its row below
    zero. The index (:meth:`swarmpc.framework.core.problem.MPCProblem.numba_args`) cuts
    each step's plane into strips of y of width ``w`` from ``y0[s]`` and sorts the
    neighbours by strip, then x: ``order`` (Ns + 1, n_nb) the neighbours, ``xs`` their x,
    ``start`` (Ns + 1, n_strips + 1) where each strip begins; only the strips that reach
    within the radius in y are searched, by x.
    """
    ns = Ns - DELAY
    n_strips = start.shape[1] - 1
    k = 0
    for s in range(DELAY, Ns):
        dx = traj[s + 1, IX] - traj[s, IX]
        dy = traj[s + 1, IY] - traj[s, IY]
        dz = traj[s + 1, IZ] - traj[s, IZ]
        rad = reach[s] + sqrt(dx * dx + dy * dy + dz * dz + NORM_EPS2)
        px = traj[s, IX]
        py = traj[s, IY]
        k_lo = 0.0
        k_hi = 0.0
        if n_strips > 1:
            k_lo = fmax(floor((py - rad - y0[s]) / w), 0.0)
            k_hi = fmin(floor((py + rad - y0[s]) / w), n_strips - 1.0)
        for strip in range(int(k_lo), int(k_hi) + 1):
            hi = start[s, strip + 1]
            t = _first_at_least(xs[s], start[s, strip], hi, px - rad)
            while t < hi and xs[s, t] <= px + rad:
                j = order[s, t]
                t += 1
                if fabs(py - nbp[j, 3 * s + 1]) > rad:
                    continue
                if fabs(traj[s, IZ] - nbp[j, 3 * s + 2]) > rad:
                    continue
                row = separation_row(traj, nbp, nbf, j, s)
                if row > 0.0:  # insert in index order (the order every-row summation adds in)
                    at = r0 + j * ns + s - DELAY
                    i = k
                    while i > 0 and idx[i - 1] > at:
                        idx[i] = idx[i - 1]
                        val[i] = val[i - 1]
                        i -= 1
                    idx[i] = at
                    val[i] = row
                    k += 1
    return k


def member_eval(z, pa):
    """Cost and violation of one population member (normalised coordinates), numba path.

    ``pa`` is the tuple built by :meth:`swarmpc.framework.core.problem.MPCProblem.numba_args`;
    its row scratch ``g`` holds the rows and, in its last slot, the search's running sum of
    the violated rows (SUM_ROWS).
    """
    x0, ufix, free, ref, Np, Ns, Nm, M, wts, mp, oxy, oz, kinds, oc, ocm, ocv, nbp, nbf = pa[:18]
    tp, wsb, traj, g, fw, U, xw = pa[18:25]
    last = g.shape[0] - 1
    g[last] = 0.0
    decode(z, x0, ufix, free, Nm, mp, U, xw)
    jxy, jz = problem_kernel(
        U,
        x0,
        ref,
        Np,
        Ns,
        Nm,
        M,
        wts,
        mp,
        oxy,
        oz,
        kinds,
        oc,
        ocm,
        ocv,
        nbp,
        nbf,
        tp,
        wsb,
        traj,
        g,
        fw,
    )
    if not SKIP_FAR_STEPS:
        return jxy + jz, add_violated(g, 0, last, 0.0)
    # the same rows added in the same order: problem_kernel summed the violated rows up to
    # the separation block into g[-1] (SUM_ROWS); then the separation block's violated rows,
    # then the workspace rows
    order, xs, start, y0, w, reach, r0, idx, val = pa[25:34]
    k = near_separation_rows(traj, nbp, nbf, Ns, order, xs, start, y0, w, reach, r0, idx, val)
    for i in range(k):
        g[last] += val[i]
    workspace_rows(traj, wsb, Ns, g, r0 + nbp.shape[0] * (Ns - DELAY))
    return jxy + jz, g[last]


def add_violated(g, lo, hi, acc):
    """``acc`` plus the positive rows of ``g[lo:hi]``, added in row order."""
    for r in range(lo, hi):
        if g[r] > 0.0:
            acc += g[r]
    return acc

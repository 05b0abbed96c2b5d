"""Compiled search loops of the population solvers (numba, nopython, nogil).

Written as plain Python over numpy so that they also run uncompiled (slowly) for debugging;
:func:`swarmpc.solvers.population.compiled_loops` compiles them per problem kernel, with the
global ``member_eval(z, pa)`` bound to that kernel's member evaluator (cost, violation;
:func:`swarmpc.framework.core.kernel.member_eval`); ``pa`` is its argument tuple. Binding it as a
global rather than passing it lets the compiled loop be kept on disk
(:mod:`swarmpc.framework.core.compile_cache`). Random numbers come
from numba's per-thread generator, seeded at the start of every solve (deterministic).
"""

from __future__ import annotations

import math

import numpy as np


def member_eval(z, pa):  # pragma: no cover - re-bound by compiled_loops
    """Placeholder re-bound to the problem kernel's member evaluator."""
    raise NotImplementedError("bound by swarmpc.solvers.population.compiled_loops")


def _better(c1, v1, c2, v2, tol):
    f1 = v1 <= tol
    f2 = v2 <= tol
    if f1 and f2:
        return c1 < c2
    if f1:
        return True
    if f2:
        return False
    return v1 < v2


def _cauchy(p):
    # eq. 28: p tan(pi (kappa - 1/2)), kappa ~ U(0, 1)
    return p * math.tan(math.pi * (np.random.random() - 0.5))


def _clip01(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


def _roulette(weights, k, out):
    """Draw k distinct indices with probability proportional to ``weights`` into ``out``."""
    n = weights.shape[0]
    w = weights.copy()
    for _j in range(k):
        tot = 0.0
        for i in range(n):
            tot += w[i]
        if tot <= 0.0:
            break
        r = np.random.random() * tot
        acc = 0.0
        pick = n - 1
        for i in range(n):
            acc += w[i]
            if acc >= r and w[i] > 0.0:
                pick = i
                break
        out[pick] = True
        w[pick] = 0.0


def _evaluate(pa, X, i, C, Vi, F, penalty, tol, ff, best, inc):
    """Evaluate member i; update the first feasible record and the incumbent (Deb's rules).

    ``inc`` = [best cost, best violation, first feasible recorded (0/1), nfev], in place.
    """
    c, v = member_eval(X[i], pa)
    inc[3] += 1.0
    C[i] = c
    Vi[i] = v
    F[i] = c + penalty * v
    if inc[2] < 0.5 and v <= tol:
        ff[:] = X[i]
        inc[2] = 1.0
    if _better(c, v, inc[0], inc[1], tol):
        inc[0] = c
        inc[1] = v
        best[:] = X[i]


def _sort_by(F, X, V, C, Vi, n):
    order = np.argsort(F[:n])
    X[:n] = X[:n][order]
    V[:n] = V[:n][order]
    C[:n] = C[:n][order]
    Vi[:n] = Vi[:n][order]
    F[:n] = F[:n][order]


def pio_family_loop(
    pa,
    pop0,
    seed,
    it1,
    it2,
    S,
    p,
    pm,
    wmin,
    wmax,
    adaptive_weight,
    mutation,
    elitist_phase2,
    np1,
    a1,
    np2,
    a2,
    penalty,
    tol,
    floor_n,
    fit_eps,
):
    """PIO (eqs. 1-2), CMPIO (ref. 45) and APCMPIO (eqs. 24-31) in one loop.

    ``mutation``: 0 none (PIO), 1 stagnation-triggered Cauchy mutation (CMPIO), 2 roulette-
    selected Cauchy mutation of round(Ñ p_m) pigeons in phase 1 and a random p_m share in
    phase 2 (APCMPIO). ``adaptive_weight``: eq. 25. ``elitist_phase2``: APCMPIO's phase 2
    (parents = best half, children moved to the parents' centre, next population = best half of
    both). Returns (best z, best cost, best violation, first feasible z, has first feasible,
    nfev, nit).
    """
    np.random.seed(seed)
    n, m = pop0.shape
    cap = 2 * n
    X = np.zeros((cap, m))
    V = np.zeros((cap, m))
    C = np.full(cap, np.inf)
    Vi = np.full(cap, np.inf)
    F = np.full(cap, np.inf)
    X[:n] = pop0
    best = np.zeros(m)
    ff = np.zeros(m)
    inc = np.array([np.inf, np.inf, 0.0, 0.0])  # best cost, best violation, has ff, nfev
    for i in range(n):
        _evaluate(pa, X, i, C, Vi, F, penalty, tol, ff, best, inc)
    hist = np.zeros(it1 + it2 + 1)
    hist[0] = inc[0] + penalty * inc[1]
    nit = 0
    gb = np.zeros(m)
    mutate = np.zeros(cap, dtype=np.bool_)
    nmut = int(round(n * pm))
    # --- phase 1: map and compass operator -------------------------------------------
    for t in range(1, it1 + 1):
        nit += 1
        decay = math.exp(-S * t)
        gb[:] = best
        fmin = np.min(F[:n])
        favg = np.mean(F[:n])
        mutate[:] = False
        if mutation == 2 and nmut > 0:
            _roulette(F[:n] - fmin + 1e-12, nmut, mutate)
        elif mutation == 1 and t > np1 and hist[t - 1 - np1] - hist[t - 1] < a1:
            mutate[:n] = True
        for i in range(n):
            w = 1.0
            if adaptive_weight:  # eq. 25
                if F[i] > favg:
                    w = wmax
                elif favg > fmin:
                    w = wmin + (wmax - wmin) * (F[i] - fmin) / (favg - fmin)
                else:
                    w = wmin
            for d in range(m):
                kap = np.random.random()
                V[i, d] = V[i, d] * decay + kap * w * (gb[d] - X[i, d])  # eqs. 1, 24
                x = X[i, d] + V[i, d]  # eq. 30
                if mutate[i]:
                    x += _cauchy(p)  # eq. 29
                X[i, d] = _clip01(x)
            _evaluate(pa, X, i, C, Vi, F, penalty, tol, ff, best, inc)
        hist[t] = inc[0] + penalty * inc[1]
    # --- phase 2: landmark operator --------------------------------------------------
    cur = n
    centre = np.zeros(m)
    for t in range(1, it2 + 1):
        nit += 1
        _sort_by(F, X, V, C, Vi, cur)
        half = max((cur + 1) // 2, floor_n)  # eq. 2: ceil(Ñ/2), with a floor
        if half > cur:
            half = cur
        wsum = 0.0
        centre[:] = 0.0
        for i in range(half):
            # fitness grows as the cost falls (docs/paper_reading.md, eqs. 2 and 31)
            wi = 1.0 / (F[i] + fit_eps)
            wsum += wi
            for d in range(m):
                centre[d] += wi * X[i, d]
        for d in range(m):
            centre[d] /= wsum
        mutate[:] = False
        if mutation == 2:
            k = int(round(half * pm))
            for _j in range(k):
                mutate[np.random.randint(0, half)] = True
        elif mutation == 1 and t > np2 and hist[it1 + t - 1 - np2] - hist[it1 + t - 1] < a2:
            mutate[:half] = True
        if elitist_phase2:
            # children of the best half (eq. 31), then the best half of parents + children
            for i in range(half):
                j = half + i
                for d in range(m):
                    kap = np.random.random()
                    step = centre[d] - X[i, d]
                    if mutate[i]:
                        step += _cauchy(p)
                    X[j, d] = _clip01(X[i, d] + kap * step)
                _evaluate(pa, X, j, C, Vi, F, penalty, tol, ff, best, inc)
            _sort_by(F, X, V, C, Vi, 2 * half)
            cur = half
        else:
            cur = half
            for i in range(cur):
                for d in range(m):
                    kap = np.random.random()
                    step = centre[d] - X[i, d]
                    if mutate[i]:
                        step += _cauchy(p)
                    X[i, d] = _clip01(X[i, d] + kap * step)  # eq. 2
                _evaluate(pa, X, i, C, Vi, F, penalty, tol, ff, best, inc)
        hist[it1 + t] = inc[0] + penalty * inc[1]
    return best, inc[0], inc[1], ff, inc[2] > 0.5, int(inc[3]), nit


def pso_loop(pa, pop0, seed, iters, inertia, c1, c2, vmax, tol):
    """Global-best PSO (ref. 56 as configured by Table 8) in [0, 1]^M with Deb's rules.

    Round 0 evaluates the initial swarm, rounds 1 .. ``iters`` move it; one evaluation site
    (``member_eval`` is inlined there: one copy of the problem kernel to compile).
    """
    np.random.seed(seed)
    n, m = pop0.shape
    X = pop0.copy()
    V = np.zeros((n, m))
    P = pop0.copy()
    PC = np.full(n, np.inf)
    PV = np.full(n, np.inf)
    best = np.zeros(m)
    bc = np.inf
    bv = np.inf
    ff = np.zeros(m)
    has_ff = False
    nfev = 0
    gb = np.zeros(m)
    for t in range(iters + 1):
        gb[:] = best
        for i in range(n):
            if t > 0:
                for d in range(m):
                    r1 = np.random.random()
                    r2 = np.random.random()
                    vel = (
                        inertia * V[i, d]
                        + c1 * r1 * (P[i, d] - X[i, d])
                        + c2 * r2 * (gb[d] - X[i, d])
                    )
                    if vel > vmax:
                        vel = vmax
                    elif vel < -vmax:
                        vel = -vmax
                    V[i, d] = vel
                    X[i, d] = _clip01(X[i, d] + vel)
            c, v = member_eval(X[i], pa)
            nfev += 1
            if t == 0:  # the personal best starts at the initial position
                PC[i] = c
                PV[i] = v
            elif _better(c, v, PC[i], PV[i], tol):
                PC[i] = c
                PV[i] = v
                P[i] = X[i]
            if not has_ff and v <= tol:
                ff[:] = X[i]
                has_ff = True
            if _better(c, v, bc, bv, tol):
                bc = c
                bv = v
                best[:] = X[i]
    return best, bc, bv, ff, has_ff, nfev, iters

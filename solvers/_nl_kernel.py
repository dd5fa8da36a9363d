"""Compiled exponential Rosenbrock steps for smooth, nonlinear modes (numba).

A mode's equations come as tapes (straight-line programs, see ``bondgraph.tape``) run by
:func:`tape_run`, so no Python is called inside a segment and nothing is compiled per
model.

The method is ``exprb32`` of Hochbruck, Ostermann and Schweitzer (SIAM J. Numer. Anal. 47
(2009) 786-803): with ``J`` the Jacobian at the step's start and ``f0 = F(y0)``,

    U  = y0 + h phi1(hJ) f0                      (exponential Rosenbrock-Euler, order 2)
    D  = F(U) - f0 - J (U - y0)                  (the nonlinear remainder)
    y1 = U + 2 h phi3(hJ) D                      (order 3; the correction is the error
                                                  estimate of U)

It is exact for the affine part of the field, whatever its stiffness, so a step spans a
switching interval when the nonlinearity is slow. Each ``phi1(A) w1 + phi3(A) w3`` is one
exponential of size n + 3 (Al-Mohy and Higham 2011), only of the dynamic block.

The step's continuous extension, ``x0 + tau phi1(tau J) f0 + 2 tau (tau/h)^2 phi3(tau J)
D``, gives the states at the Gauss-Legendre nodes (5 points, and 3 for an error
estimate). There the energy integrals, states whose rates do not depend on them, are
integrated by quadrature of their rates, under the step's error control (the
exponential formula itself, applied to them, was wrong by 9 % on a coil's loss over a
PWM interval: their rates are quadratic, the remainder ``D`` is not polynomial in
``tau``). The same nodes serve the guard checks (a crossing is refined by the Illinois
method on the extension, to a few ulps of ``t``, and the step re-taken to it) and the
window statistics.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._linalg import expm_nb

# op codes: bondgraph.tape.OPS
_CONST, _ADD, _SUB, _MUL, _DIV, _POW, _NEG = 0, 1, 2, 3, 4, 5, 6
_SQRT, _SIN, _COS, _TAN, _EXP, _LOG, _ABS, _POWI, _OUT = 7, 8, 9, 10, 11, 12, 13, 14, 15
_ASIN, _ACOS, _ATAN, _SINH, _COSH, _TANH, _ATAN2, _COPY = 16, 17, 18, 19, 20, 21, 22, 23

# segment results
SEG_END, SEG_CROSS, SEG_NONFINITE, SEG_SMALL, SEG_VIOLATED = 0, 1, 2, 4, 5
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 5.0
EPS = 2.220446049250313e-16

# the step's nodes: the midpoints of M equal parts (an open rule: a state at the step's
# start, before a fast transient has settled, is never sampled), powers of one
# exponential; the weights of the degree-7 interpolatory rule on them, and of the
# degree-3 rule on four of them (0, 2, 5, 7) for the error estimate
M_NODES = 8
_XM = (np.arange(8) + 0.5) / 8
OPEN8 = np.linalg.solve(np.vander(_XM, 8, increasing=True).T, 1.0 / np.arange(1, 9))
OPEN4 = np.zeros(8)
OPEN4[[0, 2, 5, 7]] = np.linalg.solve(np.vander(_XM[[0, 2, 5, 7]], 4, increasing=True).T,
                                      1.0 / np.arange(1, 5))
# the closed rule on the step's start, the midpoints and its end (degree 9, positive
# weights): a second error estimate, the one that sees a transient faster than the nodes
_XC = np.concatenate(([0.0], _XM, [1.0]))
CLOSED10 = np.linalg.solve(np.vander(_XC, 10, increasing=True).T, 1.0 / np.arange(1, 11))


@njit(cache=True, error_model="numpy")
def tape_run(code, consts, start, stop, R, out):
    """Run rows ``start:stop`` of a tape set on registers ``R`` into ``out``."""
    for k in range(start, stop):
        op = code[k, 0]
        d = code[k, 1]
        a = code[k, 2]
        b = code[k, 3]
        if op == _MUL:
            R[d] = R[a] * R[b]
        elif op == _ADD:
            R[d] = R[a] + R[b]
        elif op == _SUB:
            R[d] = R[a] - R[b]
        elif op == _CONST:
            R[d] = consts[a]
        elif op == _DIV:
            R[d] = R[a] / R[b]
        elif op == _POWI:
            v = R[a]
            e = b if b >= 0 else -b
            r = 1.0
            for _ in range(e):
                r *= v
            R[d] = r if b >= 0 else 1.0 / r
        elif op == _NEG:
            R[d] = -R[a]
        elif op == _OUT:
            out[d] = R[a]
        elif op == _POW:
            R[d] = R[a] ** R[b]
        elif op == _SQRT:
            R[d] = math.sqrt(R[a]) if R[a] >= 0.0 else math.nan
        elif op == _SIN:
            R[d] = math.sin(R[a])
        elif op == _COS:
            R[d] = math.cos(R[a])
        elif op == _TAN:
            R[d] = math.tan(R[a])
        elif op == _EXP:
            R[d] = math.exp(R[a]) if R[a] < 709.0 else math.inf
        elif op == _LOG:
            R[d] = math.log(R[a]) if R[a] > 0.0 else (-math.inf if R[a] == 0.0 else math.nan)
        elif op == _ABS:
            R[d] = abs(R[a])
        elif op == _ASIN:
            R[d] = math.asin(R[a]) if abs(R[a]) <= 1.0 else math.nan
        elif op == _ACOS:
            R[d] = math.acos(R[a]) if abs(R[a]) <= 1.0 else math.nan
        elif op == _ATAN:
            R[d] = math.atan(R[a])
        elif op == _SINH:
            R[d] = math.sinh(R[a])
        elif op == _COSH:
            R[d] = math.cosh(R[a])
        elif op == _TANH:
            R[d] = math.tanh(R[a])
        elif op == _ATAN2:
            R[d] = math.atan2(R[a], R[b])
        else:
            R[d] = R[a]


@njit(cache=True, error_model="numpy")
def _eval(T, which, R, t, y, n, out):
    """Tape ``which`` of the set ``T = (code, consts, starts)`` at ``(t, y[:n])``."""
    code, consts, starts = T
    R[0] = t
    for i in range(n):
        R[1 + i] = y[i]
    tape_run(code, consts, starts[which], starts[which + 1], R, out)


@njit(cache=True, error_model="numpy")
def rhs_eval(code, consts, starts, R, t, y, n, out):
    """Tape 0 (the right-hand side) at ``(t, y)`` into ``out``, callable from Python."""
    _eval((code, consts, starts), 0, R, t, y, n, out)


@njit(cache=True, error_model="numpy")
def _phisum(A, w1, w3, out):
    """``out = phi1(A) w1 + phi3(A) w3``, from one exponential of size ``n + 3``:
    the last column of the top-right block of ``exp([[A, W], [0, K]])``, ``W = [w3, 0,
    w1]``, ``K`` the 3 x 3 shift (Al-Mohy and Higham, SIAM J. Sci. Comput. 33 (2011)
    488-511, eq. 2.11)."""
    n = A.shape[0]
    W = np.zeros((n + 3, n + 3))
    for i in range(n):
        for j in range(n):
            W[i, j] = A[i, j]
        W[i, n] = w3[i]
        W[i, n + 2] = w1[i]
    W[n, n + 1] = 1.0
    W[n + 1, n + 2] = 1.0
    E = expm_nb(W, 1.0)
    for i in range(n):
        out[i] = E[i, n + 2]


@njit(cache=True, error_model="numpy")
def _dense_x(t, y, f0, Jf, D, n, h, tau, out, A, w1, w3, v):
    """The dynamic state at ``t + tau`` on the step's continuous extension:
    ``x0 + tau phi1(tau J) f0 + 2 tau (tau/h)^2 phi3(tau J) D``."""
    if tau <= 0.0:
        for i in range(n):
            out[i] = y[i]
        return
    c = 2.0 * tau * (tau / h) * (tau / h)
    for i in range(n):
        for j in range(n):
            A[i, j] = tau * Jf[i, j]
        w1[i] = tau * f0[i]
        w3[i] = c * D[i]
    _phisum(A, w1, w3, v)
    for i in range(n):
        out[i] = y[i] + v[i]


@njit(cache=True, error_model="numpy")
def _step(T, R, t, y, f0, Jf, h, n, N, y1, err, tmp, D, XN, GN, W):
    """One step of length ``h`` from ``(t, y)``; ``f0``, ``Jf`` (N x N) at ``y``.

    The dynamic states by exprb32; the states at the nodes ``tau_q = (q + 1/2) h / M``
    on the continuous extension, as powers of ``exp(h/(2M) Z)`` (``Z`` the augmented
    matrix whose exponential's last column is the extension); the energies by quadrature
    of their rates there (an open rule, degree 7). ``XN``/``GN`` get the states and rates
    at the nodes and, in the last row, at the step's end; ``err`` the error estimate: for
    the energies the larger difference from the 4-point open rule and from the closed
    10-point rule on the start, the nodes and the end (a transient faster than the nodes,
    which both open rules miss, shows there and shortens the step). Returns False when a
    value is not finite."""
    A, w1, w3, v = W
    M = XN.shape[0] - 1
    for i in range(n):
        for j in range(n):
            A[i, j] = h * Jf[i, j]
        w1[i] = h * f0[i]
        w3[i] = 0.0
    _phisum(A, w1, w3, v)
    for i in range(n):
        y1[i] = y[i] + v[i]             # U, the exponential Rosenbrock-Euler stage
        if not (v[i] - v[i] == 0.0):
            return False
    _eval(T, 0, R, t + h, y1, n, tmp)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Jf[i, j] * (y1[j] - y[j])
        D[i] = tmp[i] - f0[i] - s
    d = h / M
    Z = np.zeros((n + 3, n + 3))
    for i in range(n):
        for j in range(n):
            Z[i, j] = 0.5 * d * Jf[i, j]
        Z[i, n] = 0.5 * d * 2.0 * D[i] / (h * h)
        Z[i, n + 2] = 0.5 * d * f0[i]
    Z[n, n + 1] = 0.5 * d
    Z[n + 1, n + 2] = 0.5 * d
    H = expm_nb(Z, 1.0)                 # half a part
    E = H @ H
    vec = np.zeros(n + 3)
    vec[n + 2] = 1.0
    nxt = np.empty(n + 3)
    for q in range(M + 1):
        P = H if (q == 0 or q == M) else E
        for i in range(n + 3):
            s = 0.0
            for j in range(n + 3):
                s += P[i, j] * vec[j]
            nxt[i] = s
        for i in range(n + 3):
            vec[i] = nxt[i]
        for i in range(n):
            XN[q, i] = y[i] + vec[i]
        tq = (q + 0.5) * d if q < M else h
        _eval(T, 0, R, t + tq, XN[q], n, tmp)
        for i in range(N):
            GN[q, i] = tmp[i]
    for i in range(n):
        err[i] = XN[M, i] - y1[i]
        y1[i] = XN[M, i]
        if not (y1[i] - y1[i] == 0.0):
            return False
    for r in range(n, N):
        s8 = 0.0
        s4 = 0.0
        s10 = CLOSED10[0] * f0[r] + CLOSED10[M + 1] * GN[M, r]
        for q in range(M):
            s8 += OPEN8[q] * GN[q, r]
            s4 += OPEN4[q] * GN[q, r]
            s10 += CLOSED10[q + 1] * GN[q, r]
        y1[r] = y[r] + h * s8
        err[r] = h * max(abs(s8 - s4), abs(s8 - s10))
        XN[M, r] = y1[r]
        if not (y1[r] - y1[r] == 0.0):
            return False
    return True


@njit(cache=True, inline="always", error_model="numpy")
def _node(q, h, M):
    """Time of node ``q`` from the step's start (``q = M``: its end)."""
    return (q + 0.5) * h / M if q < M else h


@njit(cache=True, error_model="numpy")
def _guard(G, j, T, R, t, y, n, tmp):
    """``direction * g_j`` at ``(t, y)``."""
    gkind, gtape, gdir, gc, gd = G[0], G[1], G[2], G[3], G[4]
    if gkind[j] == 0:
        s = gd[j]
        for i in range(n):
            s += gc[j, i] * y[i]
    else:
        _eval(T, gtape[j], R, t, y, n, tmp)
        s = tmp[0]
    return gdir[j] * s


@njit(cache=True, error_model="numpy")
def _guard_tol(G, j, y, n, xnoise, rel, atol):
    """Noise of guard ``j`` at ``y`` (``solvers.selection.guard_noise``; ``atol`` for a
    guard that is not affine)."""
    gkind, gc, gd = G[0], G[3], G[4]
    if gkind[j] != 0:
        return atol
    a = abs(gd[j])
    b = 0.0
    for i in range(n):
        a += abs(gc[j, i]) * abs(y[i])
        b += abs(gc[j, i]) * abs(xnoise[i])
    return rel * a + b


@njit(cache=True, error_model="numpy")
def _err_norm(err, y, y1, n, N, rtol, atol):
    """RMS of the error over its tolerances: ``atol + rtol |x|`` for the dynamic states;
    for the energy integrals ``rtol`` times the largest of them (the ledger must close
    relative to the energy that flows, whatever the integrals' sizes), with a floor of
    ``1e-3 atol``."""
    s = 0.0
    for i in range(n):
        sc = atol + rtol * max(abs(y[i]), abs(y1[i]))
        e = err[i] / sc
        s += e * e
    big = 0.0
    for i in range(n, N):
        big = max(big, abs(y[i]), abs(y1[i]))
    sc = 1e-3 * atol + rtol * big
    for i in range(n, N):
        e = err[i] / sc
        s += e * e
    return math.sqrt(s / N)


@njit(cache=True, error_model="numpy")
def _observe(T, R, t, yv, n, obs_tape, src, idx, vals, tmp_obs):
    if obs_tape >= 0:
        _eval(T, obs_tape, R, t, yv, n, tmp_obs)
    for k in range(src.shape[0]):
        vals[k] = yv[idx[k]] if src[k] == 0 else tmp_obs[idx[k]]


@njit(cache=True, error_model="numpy")
def segment(T, R, G, theta, tie, xnoise, S, Q, y, F, Icnt, tmp_obs, fend, B):
    """Integrate one mode from ``F[0]`` toward ``F[1]``, stopping at the first guard
    crossing.

    ``T``: tape set (rhs is tape 0, the Jacobian tape 1); ``R``: registers (inputs and
    parameters filled); ``G``: guards (kind, tape, direction, c, d); ``theta``/``tie``:
    their thresholds and ties at the start (see ``solvers.stiff._first_crossing``),
    evaluated here when ``F[8] == 1`` (then a guard violated at the start returns
    SEG_VIOLATED, ``Icnt[3]`` the guard);
    ``S = (obs_tape, src, idx)``: the statistics' signals; ``Q = (integral, integral_sq,
    error, vmin, vmax, tmin, tmax, inwin)``; ``y`` (in/out): the full state; ``F``:
    ``[t, t_end, h, rtol, atol, max_step, rel_guard, dt_res, init, guard_atol, h_first]``
    (``t`` and ``h`` in/out; ``h_first``, out: the first step accepted); ``fend`` (out): the rate at the final state; ``B = (energy_tape, balance)``:
    the stored energy's tape (or -1) and the signs of the integrals in the ledger, whose
    per-step residual joins the error estimate;
    ``Icnt``: ``[nsteps, nfev, njev, fired guard, refinements, rejected steps]`` (in/out); ``tmp_obs``:
    room for the observed tape's outputs.

    Returns SEG_END, SEG_CROSS (``F[0]`` the crossing, ``Icnt[3]`` the guard),
    SEG_NONFINITE or SEG_SMALL (the step size underflowed).
    """
    obs_tape, src, idx = S
    integral, integral_sq, qerr, vmin, vmax, tmin, tmax, inwin = Q
    t, t_end, h = F[0], F[1], F[2]
    rtol, atol, max_step, rel, dt_res = F[3], F[4], F[5], F[6], F[7]
    gatol = F[9]                        # the absolute tolerance of non-affine guards
    N = y.shape[0]
    n = xnoise.shape[0]
    ng = theta.shape[0]
    k_sig = src.shape[0]
    M = M_NODES
    f0 = np.empty(N)
    J2 = np.empty((N, N))
    y1 = np.empty(N)
    err = np.empty(N)
    tmp = np.empty(max(N, N * N))
    D = np.empty(N)
    XN = np.empty((M + 1, N))
    GN = np.empty((M + 1, N))
    W = (np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n))
    yd = np.empty(N)
    vals = np.empty(max(k_sig, 1))
    VV = np.empty((M + 2, max(k_sig, 1)))
    TP = np.empty(M + 2)                # the statistics' points, as fractions of the step
    TP[0] = 0.0
    TP[M + 1] = 1.0
    for q in range(M):
        TP[q + 1] = (q + 0.5) / M
    gv = np.empty((max(ng, 1), M + 2))
    tl = np.empty((max(ng, 1), M + 2))
    _eval(T, 0, R, t, y, n, f0)
    Icnt[1] += 1
    for i in range(N):
        fend[i] = f0[i]
    if F[8] == 1.0:
        gkind, gc, gdir = G[0], G[3], G[2]
        for j in range(ng):
            s0 = _guard(G, j, T, R, t, y, n, tmp)
            tol0 = _guard_tol(G, j, y, n, xnoise, rel, gatol)
            if gkind[j] == 0:
                sd = 0.0
                for i in range(n):
                    sd += gc[j, i] * f0[i]
                tol0 += abs(sd) * dt_res
            if s0 > tol0:
                Icnt[3] = j
                return SEG_VIOLATED
            theta[j] = max(s0, 0.0)
            tie[j] = s0 >= -tol0
    if h <= 0.0:
        h = min(max_step, t_end - t)
    en = 1.0
    e_tape, bsign = B
    n_steps0 = Icnt[0]
    while t < t_end:
        H0 = 0.0
        if e_tape >= 0:
            _eval(T, e_tape, R, t, y, n, tmp)
            H0 = tmp[0]
        _eval(T, 1, R, t, y, n, tmp)
        Icnt[2] += 1
        for i in range(N):
            for j in range(N):
                J2[i, j] = tmp[i * N + j]
        if h > max_step:
            h = max_step
        last = False
        if t + h >= t_end or t_end - (t + h) < 1e-9 * h:
            h = t_end - t
            last = True
        while True:
            ok = _step(T, R, t, y, f0, J2, h, n, N, y1, err, tmp, D, XN, GN, W)
            Icnt[1] += 1 + M
            en = _err_norm(err, y, y1, n, N, rtol, atol) if ok else math.inf
            if ok and e_tape >= 0:
                _eval(T, e_tape, R, t + h, y1, n, tmp)
                dH = tmp[0] - H0
                rho = dH
                moved = abs(dH)
                ulps = abs(H0) + abs(tmp[0])        # the round-off of the differences
                for r in range(n, N):
                    rho -= bsign[r - n] * (y1[r] - y[r])
                    moved += abs(y1[r] - y[r])
                    ulps += abs(y1[r]) + abs(y[r])
                e = rho / (rtol * moved + 1e-3 * atol + 16.0 * EPS * ulps)
                en = math.sqrt((en * en * N + e * e) / (N + 1))
            if en <= 1.0:
                break
            Icnt[5] += 1
            fac = MIN_FACTOR if not ok else max(MIN_FACTOR, SAFETY * en ** (-1.0 / 3.0))
            h *= fac
            last = False
            if h < 16.0 * EPS * max(abs(t), 1e-300) or h < dt_res * 1e-3:
                F[0] = t
                return SEG_SMALL if ok else SEG_NONFINITE
        t_new = t_end if last else t + h
        if Icnt[0] == n_steps0:
            F[10] = h                       # the first accepted step: the next entry's guess
        # guards at the nodes (the step's start and end included)
        fired = -1
        t_fire = t_new
        for j in range(ng):
            gv[j, 0] = _guard(G, j, T, R, t, y, n, tmp)
            tl[j, 0] = _guard_tol(G, j, y, n, xnoise, rel, gatol)
            for q in range(M + 1):
                gv[j, q + 1] = _guard(G, j, T, R, t + _node(q, h, M), XN[q], n, tmp)
                tl[j, q + 1] = _guard_tol(G, j, XN[q], n, xnoise, rel, gatol)
            for q in range(1, M + 2):
                thr = theta[j] + max(tl[j, q - 1], tl[j, q])
                if gv[j, q] > thr:
                    lo = 0.0 if q == 1 else _node(q - 2, h, M)
                    if gv[j, q - 1] > thr:
                        tau = lo
                    else:
                        level = thr if (tie[j] or gv[j, q - 1] >= theta[j]) else theta[j]
                        tau = _refine(G, j, T, R, t, y, f0, J2, D, n, h, lo,
                                      _node(q - 1, h, M), gv[j, q - 1] - level,
                                      gv[j, q] - level, level, 1e-6 * tl[j, q], tmp, yd, W,
                                      Icnt)
                    if fired < 0 or t + tau < t_fire:
                        fired = j
                        t_fire = t + tau
                    break
        if fired >= 0:
            h = t_fire - t
            if h > 0.0:
                _step(T, R, t, y, f0, J2, h, n, N, y1, err, tmp, D, XN, GN, W)
                Icnt[1] += 1 + M
            else:
                for q in range(M + 1):
                    for i in range(N):
                        XN[q, i] = y[i]
                        GN[q, i] = f0[i]
                for i in range(N):
                    y1[i] = y[i]
            t_new = t_fire
        Icnt[0] += 1
        # window statistics over [t, t_new], on the nodes
        hh = t_new - t
        if inwin[0] == 1 and k_sig > 0 and hh > 0.0:
            for q in range(M + 2):              # the start, the midpoints, the end
                _observe(T, R, t + TP[q] * hh, y if q == 0 else XN[q - 1], n, obs_tape, src,
                         idx, vals, tmp_obs)
                for k in range(k_sig):
                    VV[q, k] = vals[k]
            for k in range(k_sig):
                for q in range(1, M + 1):
                    v = VV[q, k]
                    integral[k] += hh * OPEN8[q - 1] * v
                    integral_sq[k] += hh * OPEN8[q - 1] * v * v
                    qerr[k] += hh * (OPEN8[q - 1] - OPEN4[q - 1]) * v
            for k in range(k_sig):
                for sgn in (1.0, -1.0):         # the maximum, then the minimum
                    best, qb = -math.inf, 0
                    for q in range(M + 2):
                        if sgn * VV[q, k] > best:
                            best, qb = sgn * VV[q, k], q
                    tb = TP[qb] * hh
                    if 0 < qb < M + 1 and best > (sgn * vmax[k] if sgn > 0 else -vmin[k]):
                        tb, best = _extreme(T, R, t, y, f0, J2, D, n, hh, k, sgn, qb, VV, obs_tape,
                                            src, idx, vals, tmp_obs, yd, W, Icnt)
                    if sgn > 0 and best > vmax[k]:
                        vmax[k] = best
                        tmax[k] = t + tb
                    if sgn < 0 and -best < vmin[k]:
                        vmin[k] = -best
                        tmin[k] = t + tb
        for i in range(N):
            y[i] = y1[i]
            f0[i] = GN[M, i]
            fend[i] = f0[i]
        for i in range(n):
            if not (y[i] - y[i] == 0.0):
                F[0] = t_new
                return SEG_NONFINITE
        t = t_new
        F[0] = t
        if fired >= 0:
            Icnt[3] = fired
            return SEG_CROSS
        fac = MAX_FACTOR if en == 0.0 else min(MAX_FACTOR, SAFETY * en ** (-1.0 / 3.0))
        h_next = h * fac
        F[2] = max(F[2], h_next) if last else h_next
        h = F[2]
    return SEG_END


@njit(cache=True, error_model="numpy")
def _extreme(T, R, t, y, f0, J2, D, n, h, k, sgn, qb, VV, obs_tape, src, idx, vals, tmp_obs,
             yd, W, Icnt):
    """The extreme of signal ``k`` (``sgn``: +1 maximum, -1 minimum) near the statistics'
    point ``qb`` of the step, by successive parabolic interpolation on the continuous
    extension, never below the best point value. Returns ``(tau, sgn * value)``."""
    A, w1, w3, v = W
    M = VV.shape[0] - 2
    ta = 0.0 if qb == 1 else (qb - 1.5) * h / M
    tc = h if qb == M else (qb + 0.5) * h / M
    tb = (qb - 0.5) * h / M
    fa, fb, fc = sgn * VV[qb - 1, k], sgn * VV[qb, k], sgn * VV[qb + 1, k]
    scale = abs(fa) + abs(fb) + abs(fc)
    for _ in range(8):
        den = (tb - ta) * (fb - fc) - (tb - tc) * (fb - fa)
        if den == 0.0:
            break
        tp = tb - 0.5 * ((tb - ta) ** 2 * (fb - fc) - (tb - tc) ** 2 * (fb - fa)) / den
        if not (ta < tp < tc) or tp == tb:
            break
        # the parabola's own gain over the best value: below round-off, nothing to find
        gain = (fa * (tp - tb) * (tp - tc) / ((ta - tb) * (ta - tc))
                + fb * (tp - ta) * (tp - tc) / ((tb - ta) * (tb - tc))
                + fc * (tp - ta) * (tp - tb) / ((tc - ta) * (tc - tb))) - fb
        if abs(gain) <= 1e-13 * scale:
            break
        _dense_x(t, y, f0, J2, D, n, h, tp, yd, A, w1, w3, v)
        _observe(T, R, t + tp, yd, n, obs_tape, src, idx, vals, tmp_obs)
        Icnt[4] += 1
        fp = sgn * vals[k]
        step = abs(tp - tb)
        if fp > fb:                      # the new best: keep it bracketed
            if tp < tb:
                tc, fc = tb, fb
            else:
                ta, fa = tb, fb
            tb, fb = tp, fp
        elif tp < tb:
            ta, fa = tp, fp
        else:
            tc, fc = tp, fp
        if step <= 1e-9 * h or abs(fp - fb) <= 1e-13 * scale:
            break
    return tb, fb


@njit(cache=True, error_model="numpy")
def _refine(G, j, T, R, t, y, f0, J2, D, n, h, lo, hi, glo, ghi, level, ftol, tmp, yd, W,
            Icnt):
    """The time (from ``t``) in ``[lo, hi]`` where guard ``j`` reaches ``level``, by the
    Illinois method on the step's continuous extension, to a few ulps of ``t`` or until
    the guard is within ``ftol`` (a millionth of its noise) above the level."""
    if glo >= 0.0:
        return lo
    A, w1, w3, v = W
    a, b, fa, fb = lo, hi, glo, ghi
    side = 0
    for _ in range(200):
        c = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        if not (a < c < b):
            c = 0.5 * (a + b)
        _dense_x(t, y, f0, J2, D, n, h, c, yd, A, w1, w3, v)
        Icnt[4] += 1
        fc = _guard(G, j, T, R, t + c, yd, n, tmp) - level
        if fc > 0.0:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        if b - a <= 4.0 * EPS * max(abs(t + b), 1e-300) or 0.0 <= fb <= ftol:
            break
    return b

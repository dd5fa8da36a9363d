"""Hot loop of the exact piecewise-affine engine (numba).

``run`` advances from schedule edge to schedule edge, propagating with
cached matrix exponentials, locating guard crossings on the closed-form
solution and selecting the consistent mode after every event, all without
leaving compiled code. It returns to Python only to ask for something
(a mode not derived yet, a reset map not known yet, more buffer room) or
when finished/failed; it is resumable: all its state lives in ``ist``,
``fst``, ``x_cur`` and ``x_pend``, and a pending event is committed
atomically (nothing is recorded before every request is satisfied).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ._kernel_scan import eval_y, props, scan
from ._kernel_select import (SEL_INCONSISTENT, SEL_NEED_MODE, SEL_NEED_RESET,
                             lookup_mode, lookup_reset, select)
from ._linalg import copy1, expm_nb
from .affine import products_nb

# --- integer state slots (ist) ---
I_MODE, I_K, I_PEND, I_PEND_SW, I_PEND_OLD, I_PEND_FORCED = 0, 1, 2, 3, 4, 5
I_NEED_A, I_NEED_B, I_NEED_C = 6, 7, 8
I_NS, I_NE, I_NR = 9, 10, 11
I_NLOC, I_NSW, I_NSTEPS, I_NEXPM, I_HITS = 12, 13, 14, 15, 16
I_TEV, I_ZPOS, I_ZCNT, I_FULL, I_NMODES, I_NRES, I_FINAL = 17, 18, 19, 20, 21, 22, 23
N_IST = 24
# --- float state slots (fst) ---
F_T, F_TPEND = 0, 1
N_FST = 2
# pending kinds / event kinds
P_NONE, P_INIT, P_SCHED, P_GUARD = 0, 1, 2, 3
KIND_SCHEDULE, KIND_GUARD = 0, 1
# return codes
DONE, NEED_MODE, NEED_RESET, BUF_SAMPLES, BUF_EVENTS, BUF_RESETS = 0, 1, 2, 3, 4, 5
ZENO, INCONSISTENT, MAX_EVENTS = -1, -2, -3


@njit(cache=True)
def _state_at(mi, z0, tau, n, m, MT, out):
    """Exact ``[x, E]`` at ``tau`` into the mode from ``z0`` (fresh exponentials)."""
    n1 = n + 1
    nw = n1 * (n1 + 1) // 2
    y0 = np.empty(n1)
    copy1(y0, z0, n, 0, 0)
    y0[n] = 1.0
    y = np.empty(n1)
    eval_y(MT[1][mi], y0, tau, y)
    copy1(out, y, n, 0, 0)
    if m > 0:
        w0 = np.empty(nw)
        products_nb(y0, w0)
        Pg = expm_nb(MT[2][mi], tau)
        for r in range(m):
            s = z0[n + r]
            for p in range(nw):
                s += Pg[nw + r, p] * w0[p]
            out[n + r] = s
    return out


@njit(cache=True)
def _push_sample(OT, ist, t, z, mi):
    s_t, s_x, s_m = OT[0], OT[1], OT[2]
    k = ist[I_NS]
    s_t[k] = t
    for i in range(z.shape[0]):
        s_x[k, i] = z[i]
    s_m[k] = mi
    ist[I_NS] = k + 1


@njit(cache=True)
def _sample_span(t0, t1, include_end, z0, mi, n, m, MT, OT, ist, t_eval):
    """Dense output: record every ``t_eval`` point in ``[t0, t1)`` (``t1`` too
    if ``include_end``) on the exact solution from ``z0`` at ``t0``."""
    z = np.empty(z0.shape[0])
    k = ist[I_TEV]
    while k < t_eval.shape[0]:
        te = t_eval[k]
        if te > t1 or (te == t1 and not include_end):
            break
        if te <= t0:
            copy1(z, z0, z0.shape[0], 0, 0)
        else:
            _state_at(mi, z0, te - t0, n, m, MT, z)
            ist[I_NEXPM] += 2
        _push_sample(OT, ist, te, z, mi)
        k += 1
    ist[I_TEV] = k


@njit(cache=True)
def _count_teval(t1, ist, t_eval):
    k = ist[I_TEV]
    c = 0
    while k + c < t_eval.shape[0] and t_eval[k + c] <= t1:
        c += 1
    return c


@njit(cache=True)
def _handle_pending(ist, fst, x_cur, x_pend, MT, RT, OT, fp, ip, info):
    """Select, reset and commit the pending event. Returns 0 or a request code."""
    n, auto_mask, zeno_events, max_events = ip[0], ip[3], ip[5], ip[6]
    use_t_eval, reset_mode = ip[7], ip[8]
    rel, atol, zeno_window = fp[2], fp[3], fp[4]
    mode_key = MT[0]
    r_old, r_new, r_id, r_R, r_r = RT
    pend = ist[I_PEND]
    t = fst[F_TPEND]
    old_mi = ist[I_PEND_OLD]
    forced = ist[I_PEND_FORCED]
    old_key = mode_key[old_mi] if old_mi >= 0 else forced
    code = select(old_key, forced, x_pend, n, MT, RT, ist[I_NMODES], ist[I_NRES],
                  auto_mask, reset_mode == 1 and pend != P_INIT, rel, atol, info)
    if code == SEL_NEED_MODE:
        ist[I_NEED_A] = info[0]
        return NEED_MODE
    if code == SEL_NEED_RESET:
        ist[I_NEED_A] = info[0]
        ist[I_NEED_B] = info[1]
        return NEED_RESET
    if code == SEL_INCONSISTENT:
        ist[I_NEED_A] = info[2]
        ist[I_NEED_B] = forced
        return INCONSISTENT
    new_key = info[0]
    new_mi = lookup_mode(mode_key, ist[I_NMODES], new_key)
    N = x_pend.shape[0]
    x_post = np.empty(N)
    copy1(x_post, x_pend, N, 0, 0)
    ri = -1
    if pend != P_INIT and new_key != old_key and reset_mode == 1:
        ri = lookup_reset(r_old, r_new, ist[I_NRES], old_key, new_key)
        if ri < 0:
            ist[I_NEED_A] = old_key
            ist[I_NEED_B] = new_key
            return NEED_RESET
        if r_id[ri] == 1:
            ri = -1
        else:
            changed = False
            for i in range(N):
                s = r_r[ri, i]
                for k in range(N):
                    s += r_R[ri, i, k] * x_pend[k]
                x_post[i] = s
                changed = changed or s != x_pend[i]
            if not changed:
                ri = -1          # a no-op jump is not recorded
    # room for everything this commit writes
    n_smp = 0 if use_t_eval else (1 if pend == P_INIT else 2)
    if ist[I_NS] + n_smp > OT[0].shape[0]:
        ist[I_NEED_C] = n_smp
        return BUF_SAMPLES
    if pend != P_INIT and ist[I_NE] + 1 > OT[3].shape[0]:
        return BUF_EVENTS
    if ri >= 0 and ist[I_NR] + 1 > OT[8].shape[0]:
        return BUF_RESETS
    # --- commit ---
    if pend == P_INIT:
        if not use_t_eval:
            _push_sample(OT, ist, t, x_post, new_mi)
    else:
        if not use_t_eval:
            _push_sample(OT, ist, t, x_pend, old_mi)
            _push_sample(OT, ist, t, x_post, new_mi)
        e_t, e_sw, e_kind, e_old, e_new = OT[3], OT[4], OT[5], OT[6], OT[7]
        k = ist[I_NE]
        e_t[k] = t
        e_sw[k] = ist[I_PEND_SW]
        e_kind[k] = KIND_GUARD if pend == P_GUARD else KIND_SCHEDULE
        e_old[k] = old_mi
        e_new[k] = new_mi
        ist[I_NE] = k + 1
        if pend == P_GUARD:
            ist[I_NLOC] += 1
        if new_key != old_key:
            ist[I_NSW] += 1
        if ri >= 0:
            rr_t, rr_old, rr_new, rr_xb, rr_xa = OT[8], OT[9], OT[10], OT[11], OT[12]
            k = ist[I_NR]
            rr_t[k] = t
            rr_old[k] = old_mi
            rr_new[k] = new_mi
            for i in range(N):
                rr_xb[k, i] = x_pend[i]
                rr_xa[k, i] = x_post[i]
            ist[I_NR] = k + 1
    copy1(x_cur, x_post, N, 0, 0)
    fst[F_T] = t
    ist[I_MODE] = new_mi
    ist[I_PEND] = P_NONE
    ist[I_FULL] = 0 if pend == P_GUARD else 1
    if pend == P_INIT:
        return DONE
    # chattering watch: a ring of the last zeno_events + 1 event times
    z_t, z_mask = OT[13], OT[14]
    Z = z_t.shape[0]
    pos = ist[I_ZPOS]
    z_t[pos] = t
    z_mask[pos] = (old_key ^ new_key) | (np.int64(1) << ist[I_PEND_SW])
    pos = (pos + 1) % Z
    ist[I_ZPOS] = pos
    ist[I_ZCNT] += 1
    if ist[I_ZCNT] >= Z and t - z_t[pos] <= zeno_window:
        return ZENO
    if ist[I_NE] >= max_events:
        return MAX_EVENTS
    return DONE


@njit(cache=True)
def run(ist, fst, x_cur, x_pend, IN, MT, CT, RT, OT, fp, ip):
    """Advance the simulation until done or until Python must act.

    Returns one of ``DONE``, ``NEED_MODE``, ``NEED_RESET``, ``BUF_*`` (request
    codes, resumable) or ``ZENO``, ``INCONSISTENT``, ``MAX_EVENTS`` (failures).
    """
    sched_t, sched_b, t_eval = IN
    t_end, max_step, rel, atol = fp[0], fp[1], fp[2], fp[3]
    n, m, ctrl_mask, nsub_min = ip[0], ip[1], ip[2], ip[4]
    use_t_eval = ip[7]
    n1 = n + 1
    nw = n1 * (n1 + 1) // 2
    N = n + m
    K = sched_t.shape[0]
    info = np.zeros(3, dtype=np.int64)
    counters = np.zeros(2, dtype=np.int64)
    y0 = np.empty(n1)
    w0 = np.empty(nw)
    ystar = np.empty(n1)
    z = np.empty(N)
    while True:
        if ist[I_PEND] != P_NONE:
            code = _handle_pending(ist, fst, x_cur, x_pend, MT, RT, OT, fp, ip, info)
            if code != DONE:
                return code
            continue
        t = fst[F_T]
        mi = ist[I_MODE]
        if t >= t_end:
            if use_t_eval:
                need = _count_teval(t_end, ist, t_eval)
                if ist[I_NS] + need > OT[0].shape[0]:
                    ist[I_NEED_C] = need
                    return BUF_SAMPLES
                for q in range(need):        # points at t_end after an event there
                    _push_sample(OT, ist, t_eval[ist[I_TEV]], x_cur, mi)
                    ist[I_TEV] += 1
            elif ist[I_FINAL] == 0:
                if ist[I_NS] + 1 > OT[0].shape[0]:
                    ist[I_NEED_C] = 1
                    return BUF_SAMPLES
                _push_sample(OT, ist, t, x_cur, mi)
            ist[I_FINAL] = 1
            return DONE
        # --- next interval [t, t_next] ---
        k = ist[I_K]
        is_edge = k < K
        t_next = sched_t[k] if is_edge else t_end
        if t_next - t > max_step:
            t_next = t + max_step
            is_edge = False
        is_last = (not is_edge) and t_next >= t_end
        if is_last:
            t_next = t_end
        h = t_next - t
        if use_t_eval:
            need = _count_teval(t_next, ist, t_eval)
            if ist[I_NS] + need > OT[0].shape[0]:
                ist[I_NEED_C] = need
                return BUF_SAMPLES
        copy1(y0, x_cur, n, 0, 0)
        y0[n] = 1.0
        Psub = np.empty((n1, n1))
        Ph = np.empty((n1, n1))
        PE = np.empty((m, nw))
        nsub = 1
        j = -1
        tau = 0.0
        if h > 0.0:
            counters[0] = 0
            counters[1] = 0
            Psub, Ph, PE, nsub = props(mi, h, ist[I_FULL] == 1, abs(t) + abs(t_next),
                                       nsub_min, n, m, MT, CT, counters)
            ist[I_NEXPM] += counters[0]
            ist[I_HITS] += counters[1]
            j, tau, nev = scan(mi, y0, h, t, Psub, nsub, n, MT, rel, atol, ystar)
            ist[I_NEXPM] += nev
        ist[I_NSTEPS] += 1
        t_ev = t + tau
        if tau >= h or t_ev > t_next:
            t_ev = t_next
        if use_t_eval:
            _sample_span(t, t_ev if j >= 0 else t_next, j < 0 and is_last, x_cur, mi, n, m,
                         MT, OT, ist, t_eval)
        if j >= 0:
            # guard crossing at t + tau
            copy1(x_pend, ystar, n, 0, 0)
            if m > 0:
                _state_at(mi, x_cur, tau, n, m, MT, z)
                ist[I_NEXPM] += 2
                copy1(x_pend, z, m, n, n)
            key = MT[0][mi]
            sw = MT[12][mi, j]
            fst[F_TPEND] = t_ev
            ist[I_PEND] = P_GUARD
            ist[I_PEND_SW] = sw
            ist[I_PEND_OLD] = mi
            ist[I_PEND_FORCED] = key ^ (np.int64(1) << sw)
            continue
        # no crossing: step to the interval end
        if h > 0.0:
            for i in range(n):
                s = 0.0
                for q in range(n1):
                    s += Ph[i, q] * y0[q]
                z[i] = s
            if m > 0:
                products_nb(y0, w0)
                for r in range(m):
                    s = x_cur[n + r]
                    for p in range(nw):
                        s += PE[r, p] * w0[p]
                    z[n + r] = s
            copy1(x_cur, z, N, 0, 0)
        fst[F_T] = t_next
        ist[I_FULL] = 1
        if is_edge:
            ist[I_K] = k + 1
            key = MT[0][mi]
            new_key = (key & ~ctrl_mask) | sched_b[k]
            if new_key != key:
                diff = new_key ^ key
                b = 0
                while not (diff >> b) & 1:
                    b += 1
                copy1(x_pend, x_cur, N, 0, 0)
                fst[F_TPEND] = t_next
                ist[I_PEND] = P_SCHED
                ist[I_PEND_SW] = b
                ist[I_PEND_OLD] = mi
                ist[I_PEND_FORCED] = new_key

"""Hot loop of the exact piecewise-affine engine (numba).

``run`` advances from schedule edge to schedule edge, propagating with
cached matrix exponentials (``expmv`` on truncated intervals; the steps
themselves are in :mod:`solvers.exact.step`), locating
guard crossings on the closed-form solution and selecting the consistent
mode after every event, all in compiled code. It returns to Python only to
ask for something (a mode not derived yet, a reset map not known yet, more
buffer room) or when finished/failed. It is resumable: its whole state is
in the packed arrays ``F``/``I`` (:mod:`solvers.exact.layout`), and a
pending event is committed atomically (nothing is recorded before every
request is satisfied).

Output tables (columns are records): samples ``SF[:, k] = [t, x...]``,
``SI[k] = mode``; events ``EF[k] = t``, ``EI[:, k] = [switch, kind, old mode,
new mode]``; resets
``RSF[k] = [t, x_before..., x_after...]``, ``RSI[k] = [old, new]``; the
chattering ring ``ZF`` (times), ``ZI`` (switch masks).
"""
from __future__ import annotations

from numba import njit

from .layout import (F_MAXSTEP, F_PVA, F_T, F_TEND, F_TPEND, F_WA, F_WB, F_ZWIN, I_CPG, I_CTRL,
                     I_CBULK, I_FCF, I_FSNAP0, I_FSNAP1, I_FYS, I_ICI, I_LC, I_LCI, I_NMODES, I_S,
                     I_SNAP, I_SNAPM0, I_SNAPM1, I_STATS, I_TRK, I_FCMP, I_FINAL, I_FMF, I_FRESH,
                     I_FS0, I_FULL, I_FW1, I_FW2, I_FWV, I_FWV2, I_FX, I_FXC, I_FXP, I_FXQ, I_FY0,
                     I_FZ, I_HITS, I_ICNT, I_IINFO, I_IMI, I_IRI, I_K, I_LF, I_LI, I_LRI, I_M,
                     I_MAXEV, I_MODE, I_N, I_N1, I_NB, I_NE, I_NEED_A, I_NEED_B, I_NEED_C, I_NLOC,
                     I_NR, I_NS, I_NSTEPS, I_NSW, I_NW, I_OAL, I_OG, I_ONG, I_PEND, I_PEND_FORCED,
                     I_PEND_OLD, I_PEND_SW, I_PVK, I_RESETMODE, I_TEV, I_USETEV, I_ZCNT, I_ZPOS)
from .kmath import copyv, expmv, mv, raw, unmanaged2
from .step import (acc, advance, advance_poly, energy, flush_energies, noise, products,
                   push_sample, state_at, step_cached)
from .stats import buffer_add, flush_slot, moments_direct, track_at, track_stretch
from .scan import cache_fill, cache_lookup, nsub_for, scan
from .select import (SEL_INCONSISTENT, SEL_NEED_MODE, SEL_NEED_RESET, apply_reset, lookup_mode,
                     lookup_reset, select)

# pending kinds / event kinds, return codes (numba-free module, re-exported here)
from .codes import (BUF_EVENTS, BUF_RESETS, BUF_SAMPLES, DONE,  # noqa: F401
                    INCONSISTENT, KIND_GUARD, KIND_SCHEDULE, MAX_EVENTS, NEED_MODE, NEED_RESET,
                    NONFINITE, P_GUARD, P_INIT, P_NONE, P_SCHED, ZENO)


@njit(cache=True, inline="always")
def finite(F, x, N):
    """True when ``F[x:x+N]`` holds no NaN and no infinity."""
    for i in range(N):
        v = F[x + i]
        if v - v != 0.0:
            return False
    return True


@njit(cache=True, inline="always")
def snapshot(F, I, x, N, mi, which):
    """The window-start (``which = 1``) or window-end (2) state: the left limit."""
    if I[I_SNAP] & which:
        return
    dst = I[I_FSNAP0] if which == 1 else I[I_FSNAP1]
    copyv(F, x, dst, N)
    if which == 1:
        I[I_SNAPM0] = mi
    else:
        I[I_SNAPM1] = mi
    I[I_SNAP] |= which


@njit(cache=True)
def flush_all(F, I):
    """Every cache slot's window sums into its mode's integrals (end of the run)."""
    S = I[I_S]
    for mi in range(I[I_NMODES]):
        ci = I[I_ICI] + mi * I[I_LCI]
        for s in range(I[ci]):
            flush_slot(F, I, mi, I[I_FCF] + (mi * S + s) * I[I_LC])


@njit(cache=True)
def run(F, I, sched_t, sched_b, t_eval, SF, SI, EF, EI, RSF, RSI, ZF, ZI):
    """Advance the simulation until done or until Python must act.

    Returns ``DONE``, a resumable request (``NEED_MODE``, ``NEED_RESET``,
    ``BUF_*``) or a failure (``ZENO``, ``INCONSISTENT``, ``MAX_EVENTS``).
    """
    # sizes first, then raw pointers: no reference counting and no negative-index
    # fix-up in the loop (see raw)
    K, n_tev, nz = sched_t.shape[0], t_eval.shape[0], ZF.shape[0]
    cap_s, cap_e, cap_r, ld_e = SF.shape[1], EF.shape[0], RSF.shape[0], EI.shape[1]
    F, I, sched_t, sched_b, t_eval = raw(F), raw(I), raw(sched_t), raw(sched_b), raw(t_eval)
    SF, SI, EF, EI = raw(SF), raw(SI), raw(EF), raw(EI)
    RSF, RSI, ZF, ZI = unmanaged2(RSF), unmanaged2(RSI), raw(ZF), raw(ZI)
    n, m, n1, nw, nb = I[I_N], I[I_M], I[I_N1], I[I_NW], I[I_NB]
    N = n + m
    t_end, max_step = F[F_TEND], F[F_MAXSTEP]
    ctrl_mask = I[I_CTRL]
    use_t_eval = I[I_USETEV] == 1
    x, xp, z = I[I_FX], I[I_FXP], I[I_FZ]
    y0 = I[I_FY0]
    wv, wv2, w1, w2 = I[I_FWV], I[I_FWV2], I[I_FW1], I[I_FW2]
    s0 = I[I_FS0]
    xq, xc, info = I[I_FXQ], I[I_FXC], I[I_IINFO]
    reset_mode, max_ev = I[I_RESETMODE], I[I_MAXEV]
    zwin = F[F_ZWIN]
    stats = I[I_STATS] == 1
    ys = I[I_FYS]
    while True:
        pend = I[I_PEND]
        if pend != P_NONE:
            # ---- pending event: select the consistent mode, reset, commit ----
            old_mi = I[I_PEND_OLD]
            forced = I[I_PEND_FORCED]
            old_key = I[I[I_IMI] + old_mi * I[I_LI]] if old_mi >= 0 else forced
            noise(F, I, old_mi, xp)
            code = select(F, I, old_key, forced, xp, xc, reset_mode == 1 and pend != P_INIT,
                          old_mi)
            if code == SEL_NEED_MODE:
                I[I_NEED_A] = I[info]
                return NEED_MODE
            if code == SEL_NEED_RESET:
                I[I_NEED_A] = I[info]
                I[I_NEED_B] = I[info + 1]
                return NEED_RESET
            if code == SEL_INCONSISTENT:
                I[I_NEED_A] = I[info + 2]
                I[I_NEED_B] = forced
                if pend == P_SCHED:              # the failure's sample: energies up to date
                    flush_energies(F, I, x)
                    copyv(F, x + n, xp + n, m)
                return INCONSISTENT
            new_key = I[info]
            new_mi = lookup_mode(I, new_key)
            jumped = False
            xn = xp                             # the state after the event
            if pend != P_INIT and new_key != old_key and reset_mode == 1:
                ri = lookup_reset(I, old_key, new_key)
                if ri < 0:
                    I[I_NEED_A] = old_key
                    I[I_NEED_B] = new_key
                    return NEED_RESET
                if I[I[I_IRI] + I[I_LRI] * ri + 2] == 0:
                    jumped = apply_reset(F, I, ri, xp, xq)   # a no-op jump is not recorded
                    if jumped:
                        xn = xq
            # room for everything this commit writes
            n_smp = 0 if use_t_eval else (1 if pend == P_INIT else 2)
            if I[I_NS] + n_smp > cap_s:
                I[I_NEED_C] = n_smp
                return BUF_SAMPLES
            if pend != P_INIT and I[I_NE] + 1 > cap_e:
                return BUF_EVENTS
            if jumped and I[I_NR] + 1 > cap_r:
                return BUF_RESETS
            t = F[F_TPEND]
            if pend == P_SCHED and (n_smp > 0 or jumped) and m > 0:
                # the energies are read here: bring them up to date (a schedule event
                # carries them in x; resets never change them)
                flush_energies(F, I, x)
                copyv(F, x + n, xp + n, m)
                if jumped:
                    copyv(F, x + n, xq + n, m)
            if n_smp == 2:
                push_sample(SF, cap_s, SI, I, t, F, xp, N, old_mi)
            if n_smp > 0:
                push_sample(SF, cap_s, SI, I, t, F, xn, N, new_mi)
            if jumped:
                cm = I[I_FCMP]
                for i in range(N):
                    if F[xq + i] != F[xp + i]:
                        F[cm + i] = 0.0        # a jump: the old low part is void
            # a schedule event leaves the energies in x (their pending slot sums apply to
            # them); an event located inside an interval carries them up to its time
            copyv(F, xn, x, n if pend == P_SCHED else N)
            F[F_T] = t
            I[I_MODE] = new_mi
            if jumped or new_mi != old_mi:
                I[I_TRK] = -1
            if pend == P_INIT and stats and t >= F[F_WA]:
                snapshot(F, I, x, N, new_mi, 1)      # the window starts with the run
            I[I_PEND] = P_NONE
            I[I_FULL] = 0 if pend == P_GUARD else 1
            I[I_FRESH] = 0 if jumped else 1     # the selection's guard values hold
            if pend == P_INIT:
                continue
            k = I[I_NE]
            EF[k] = t
            EI[k] = I[I_PEND_SW]
            EI[ld_e + k] = KIND_GUARD if pend == P_GUARD else KIND_SCHEDULE
            EI[2 * ld_e + k] = old_mi
            EI[3 * ld_e + k] = new_mi
            I[I_NE] = k + 1
            if pend == P_GUARD:
                I[I_NLOC] += 1
            if new_key != old_key:
                I[I_NSW] += 1
            if jumped:
                k = I[I_NR]
                RSF[k, 0] = t
                for i in range(N):
                    RSF[k, 1 + i] = F[xp + i]
                    RSF[k, 1 + N + i] = F[xq + i]
                RSI[k, 0] = old_mi
                RSI[k, 1] = new_mi
                I[I_NR] = k + 1
            # chattering watch: a ring of the last zeno_events + 1 event times
            pos = I[I_ZPOS]
            ZF[pos] = t
            ZI[pos] = (old_key ^ new_key) | (1 << I[I_PEND_SW])
            pos += 1
            if pos == nz:
                pos = 0
            I[I_ZPOS] = pos
            I[I_ZCNT] += 1
            if I[I_ZCNT] >= nz and t - ZF[pos] <= zwin:
                flush_energies(F, I, x)
                return ZENO
            if I[I_NE] >= max_ev:
                flush_energies(F, I, x)
                return MAX_EVENTS
            continue
        t = F[F_T]
        mi = I[I_MODE]
        mb = I[I_FMF] + mi * I[I_LF]
        irow = I[I_IMI] + mi * I[I_LI]
        if t >= t_end:
            flush_energies(F, I, x)
            if use_t_eval:
                need = 0
                while I[I_TEV] + need < n_tev and t_eval[I[I_TEV] + need] <= t_end:
                    need += 1
                if I[I_NS] + need > cap_s:
                    I[I_NEED_C] = need
                    return BUF_SAMPLES
                for _ in range(need):        # points at t_end after an event there
                    push_sample(SF, cap_s, SI, I, t_eval[I[I_TEV]], F, x, N, mi)
                    I[I_TEV] += 1
            elif I[I_FINAL] == 0:
                if I[I_NS] + 1 > cap_s:
                    I[I_NEED_C] = 1
                    return BUF_SAMPLES
                push_sample(SF, cap_s, SI, I, t, F, x, N, mi)
            I[I_FINAL] = 1
            if stats:
                snapshot(F, I, x, N, mi, 2)
                flush_all(F, I)
            return DONE
        # --- next interval [t, t_next] ---
        k = I[I_K]
        is_edge = k < K
        t_next = sched_t[k] if is_edge else t_end
        if t_next - t > max_step:
            t_next = t + max_step
            is_edge = False
        if stats:                               # window ends split their interval
            if t < F[F_WA] < t_next:
                t_next = F[F_WA]
                is_edge = False
            elif t < F[F_WB] < t_next:
                t_next = F[F_WB]
                is_edge = False
        is_last = (not is_edge) and t_next >= t_end
        if is_last:
            t_next = t_end
        h = t_next - t
        if use_t_eval:
            need = 0
            while I[I_TEV] + need < n_tev and t_eval[I[I_TEV] + need] <= t_next:
                need += 1
            if I[I_NS] + need > cap_s:
                I[I_NEED_C] = need
                return BUF_SAMPLES
        copyv(F, x, y0, n)
        F[y0 + n] = 1.0
        inwin = stats and h > 0.0 and t >= F[F_WA] and t_next <= F[F_WB]
        j = -1
        tau = 0.0
        crow = -1
        nsub = 1
        if h > 0.0:
            nsub = nsub_for(F, I, mi, h)
            if I[I_FULL] == 1:                  # cached propagators of (mode, h)
                crow = cache_lookup(F, I, mi, h, nsub, abs(t) + abs(t_next))
                if crow >= 0:
                    I[I_HITS] += 1
                else:
                    crow = cache_fill(F, I, mi, h, nsub)
            if I[irow + 1] > 0:
                j, tau = scan(F, I, mi, h, t, crow, nsub)
        I[I_FRESH] = 0
        I[I_NSTEPS] += 1
        t_ev = t + tau
        if tau >= h or t_ev > t_next:
            t_ev = t_next
        if use_t_eval:
            # dense output: t_eval points in [t, t_stop) (t_end too at the end)
            t_stop = t_ev if j >= 0 else t_next
            kq = I[I_TEV]
            if kq < n_tev and t_eval[kq] <= t_stop:
                flush_energies(F, I, x)
            while kq < n_tev:
                te = t_eval[kq]
                if te > t_stop or (te == t_stop and not (j < 0 and is_last)):
                    break
                state_at(F, I, mi, x, max(te - t, 0.0), s0)
                push_sample(SF, cap_s, SI, I, te, F, s0, N, mi)
                kq += 1
            I[I_TEV] = kq
            copyv(F, x, y0, n)               # state_at reused y0
            F[y0 + n] = 1.0
        if j >= 0:
            # guard crossing at t + tau: x (as an increment, like E) and E exactly
            flush_energies(F, I, x)
            if I[I_PVK] > 0 and F[F_PVA] == 0.0 and I[I[I_ICNT]] == 0:
                advance_poly(F, I, I[I_PVK], tau, x, xp)    # the root's own polynomial
            else:
                advance(F, I, mi, tau, x, xp)
            if m > 0:
                t0 = 0.0
                if crow >= 0 and I[I[I_ICNT]] > 0:
                    # whole sub-steps with the cached exp(G h/nsub), then expmv
                    products(F, y0, n1, wv)
                    for r in range(m):
                        F[wv + nw + r] = 0.0
                    for _ in range(I[I[I_ICNT]]):
                        mv(F, crow + I[I_CPG], nb, wv, wv2)
                        copyv(F, wv2, wv, nb)
                    t0 = I[I[I_ICNT]] * (h / nsub)
                    expmv(F, mb + I[I_OG], nb, F[mb + I[I_ONG]], tau - t0, wv, wv2, w1, w2)
                    alpha = F[mb + I[I_OAL]]
                    for r in range(m):
                        acc(F, I[I_FCMP], n + r, F[x + n + r], F[wv2 + nw + r] / alpha,
                             xp + n + r)
                else:
                    energy(F, I, mi, x, tau, xp, True)
            if not finite(F, xp, N):
                F[F_TPEND] = t
                I[I_NEED_A] = mi
                return NONFINITE
            if inwin and tau > 0.0:
                moments_direct(F, I, mi, y0, tau)
                if I[I_TRK] != mi:
                    track_at(F, I, mi, y0, t)
                copyv(F, xp, ys, n)
                F[ys + n] = 1.0
                track_stretch(F, I, mi, y0, ys, t, tau)
            if stats and t_ev == F[F_WA]:          # a crossing exactly at the window start
                snapshot(F, I, xp, N, mi, 1)
            if stats and t_ev >= F[F_WB]:
                snapshot(F, I, xp, N, mi, 2)
            sw = I[irow + 3 + 2 * j]
            F[F_TPEND] = t_ev
            I[I_PEND] = P_GUARD
            I[I_PEND_SW] = sw
            I[I_PEND_OLD] = mi
            I[I_PEND_FORCED] = I[irow] ^ (1 << sw)
            continue
        # no crossing: step to the interval end
        if h > 0.0:
            if crow >= 0:
                step_cached(F, I, crow, x)      # in place; energies deferred to the slot
                if inwin:
                    buffer_add(F, I, mi, crow, t, y0)
            else:
                flush_energies(F, I, x)
                advance(F, I, mi, h, x, z)
                if m > 0:
                    energy(F, I, mi, x, h, z, True)
                copyv(F, z, x, N)
                if inwin:
                    moments_direct(F, I, mi, y0, h)
            if not finite(F, x, n):            # (the energies: checked when read)
                F[F_TPEND] = t
                I[I_NEED_A] = mi
                return NONFINITE
            if inwin and not (crow >= 0 and F[crow + I[I_CBULK]] == 1.0):
                if I[I_TRK] != mi:
                    track_at(F, I, mi, y0, t)
                copyv(F, x, ys, n)
                F[ys + n] = 1.0
                track_stretch(F, I, mi, y0, ys, t, h)
                I[I_TRK] = mi
        F[F_T] = t_next
        if stats and (t_next == F[F_WA] or t_next == F[F_WB]):
            flush_energies(F, I, x)
            if t_next == F[F_WA]:
                snapshot(F, I, x, N, mi, 1)
            if t_next == F[F_WB]:
                snapshot(F, I, x, N, mi, 2)
        I[I_FULL] = 1
        if is_edge:
            I[I_K] = k + 1
            key = I[irow]
            new_key = (key & ~ctrl_mask) | sched_b[k]
            if new_key != key:
                diff = new_key ^ key
                b = 0
                while not (diff >> b) & 1:
                    b += 1
                copyv(F, x, xp, n)              # the energies stay in x (see the commit)
                F[F_TPEND] = t_next
                I[I_PEND] = P_SCHED
                I[I_PEND_SW] = b
                I[I_PEND_OLD] = mi
                I[I_PEND_FORCED] = new_key
        if h > 0.0 and I[I_PEND] == P_NONE:
            noise(F, I, mi, x)                  # (an event sets it itself)

"""Memory layout of the exact engine: everything the hot loop touches lives in
one float64 array ``F`` and one int64 array ``I``.

Why: numba reference-counts every array handed to a function (atomically),
and the per-interval work is only a few hundred flops, so passing a dozen
arrays through a few calls per interval would cost more than the physics.
With two arrays, seen as raw pointers inside the kernel
(:func:`solvers._kern_math.raw`: no owner, no negative-index fix-up), the
bookkeeping is gone.

``I`` starts with fixed slots (state, parameters, dimensions, offsets);
``F`` with the float state. Then come work vectors and the tables:

* mode ``mi``: floats at ``I[I_FMF] + mi * I[I_LF]`` -- ``M`` (n1 x n1, row
  major, at +OM), the generator ``G`` of ``[vech(y y^T), E]`` (nb x nb, +OG),
  the fastest oscillation (+OOM), ``||M||_1`` (+ONM), ``||G||_1`` (+ONG), the
  power of two ``alpha`` the integrand rows of ``G`` are scaled by (+OAL: the
  ``E`` part of ``[w, E]`` propagated with this ``G`` is ``alpha E``),
  ``||K||_1`` of its products' block (+ONK), the number of nonzero rows of ``M``
  (+ORK), then per guard ``j`` at
  ``+OGD + j*GS``: ``G0 = [c, d]``, ``G1 = G0 M``, ``G2 = G1 M``, ``|G0|``,
  ``|G0||M|`` (n1 each), a flag, 1 if the guard moves in the mode
  (``G1 != 0``), and ``sum_{i<n} |c_i|``; ints at
  ``I[I_IMI] + mi * I[I_LI]``: ``[key, n_guards, dir_0, switch_0, ...]``.
* cache slot ``(mi, s)``: floats at ``I[I_FCF] + (mi*S + s) * I[I_LC]`` --
  ``h``, ``expm(M h/nsub)`` (+CPS) and ``expm(M h)`` (+CPH) in increment form
  (``S`` then the row flags ``f``, ``exp @ y = f * y + S @ y``: see
  :func:`solvers._linalg.expm2_inc_nb`), ``expm(G h/nsub)`` (+CPG), energy rows
  of ``expm(G h)`` (+CPE, by column: ``[p * m + r]``); ints at
  ``I[I_ICI] + mi * (2 + S)``: ``[count, next, nsub_0, ...]``.
* reset ``ri``: floats ``[R (N x N), r (N)]`` at ``I[I_FRF] + ri * (N*N + N)``,
  ints ``[old key, new key, is_identity, k, rows...]`` at ``I[I_IRI] + ri * I[I_LRI]``
  (``rows[:k]``: the rows of ``[R, r]`` that are not identity rows, ascending).

Examples
--------
>>> lay = Layout(n=2, m=1, gmax=2, cap=4, rcap=2)
>>> F, I = lay.allocate()
>>> int(I[I_N]), int(I[I_NB]), F.size == lay.nf
(2, 7, True)
"""
from __future__ import annotations

import numpy as np

# ---- fixed int slots: kernel state ----
(I_MODE, I_K, I_PEND, I_PEND_SW, I_PEND_OLD, I_PEND_FORCED, I_NEED_A, I_NEED_B, I_NEED_C,
 I_NS, I_NE, I_NR, I_NLOC, I_NSW, I_NSTEPS, I_NEXPM, I_HITS, I_TEV, I_ZPOS, I_ZCNT, I_FULL,
 I_NMODES, I_NRES, I_FINAL) = range(24)
# parameters
I_CTRL, I_AUTO, I_NSUBMIN, I_MAXEV, I_USETEV, I_RESETMODE = range(24, 30)
# dimensions
I_N, I_M, I_N1, I_NW, I_NB, I_GMAX, I_W, I_S = range(30, 38)
# offsets inside a mode row / cache row, row lengths
I_OM, I_OG, I_OOM, I_ONM, I_ONG, I_OGD, I_GS, I_LF = range(38, 46)
I_CPS, I_CPH, I_CPG, I_CPE, I_LC, I_LI, I_LCI = range(46, 53)
# section bases in F
(I_FX, I_FXP, I_FXQ, I_FXC, I_FZ, I_FY0, I_FYA, I_FYB, I_FYBUF, I_FYS, I_FWV, I_FWV2, I_FW1,
 I_FW2, I_FS0, I_FS1, I_FS2, I_FS3, I_FTH, I_FSA, I_FDA, I_FMF, I_FCF, I_FRF) = range(53, 77)
# section bases in I
I_IINFO, I_ICNT, I_IVIS, I_IBITS, I_IMI, I_ICI, I_IRI = range(77, 84)
# more: mode-row offsets of alpha (OAL) and ||K||_1 (ONK); F sections: running max |x|
# (FXS, n), per-guard noise floors (FFL, gmax), state noise at the last event (FSG, n),
# compensation of the state sums (FCMP, N), a guard's Taylor coefficients (FPC), the
# Taylor vectors of y on a crossing's sub-step (FPV); state: FRESH = 1 when F[I_FSA:]
# holds the guard values of the mode's selection at the current state, PVK = number of
# Taylor vectors at FPV (0: none; F_PVA is their sub-step start)
I_OAL, I_FXS, I_FFL, I_FSG, I_FCMP, I_ONK, I_FPC, I_FRESH, I_FPV, I_PVK = range(84, 94)
# mode-row offset of the number of nonzero rows of M (ORK, a bound on its rank)
I_ORK = 94
# length of a reset's int entry (LRI)
I_LRI = 95
N_IHEAD = 96
N_POLY = 3 * 33         # 3 derivative orders x (KP + 1) terms, see solvers._kern_roots
N_PVEC = 35             # Taylor vectors kept (KP + 3)
# ---- fixed float slots ----
# F_RELX: state noise per unit of its running max |x|; F_DT: time resolution
# (F_ATOL is kept for the record: no kernel reads it since guards are scale-aware)
F_T, F_TPEND, F_TEND, F_MAXSTEP, F_REL, F_ATOL, F_ZWIN, F_RELX, F_DT, F_PVA = range(10)
N_FHEAD = 10

CACHE_SLOTS = 4


class Layout:
    """Offsets of every section for given sizes; ``allocate`` builds ``F, I``."""

    def __init__(self, n, m, gmax, cap, rcap):
        self.n, self.m, self.gmax, self.cap, self.rcap = n, m, gmax, cap, rcap
        n1 = n + 1
        nw = n1 * (n1 + 1) // 2
        nb = nw + m
        N = n + m
        S = CACHE_SLOTS
        self.n1, self.nw, self.nb, self.N, self.S = n1, nw, nb, N, S
        W = max(nb, N) + 1
        g = max(gmax, 1)
        # mode row
        self.om, self.og = 0, n1 * n1
        self.oom = self.og + nb * nb
        self.onm, self.ong, self.oal = self.oom + 1, self.oom + 2, self.oom + 3
        self.onk, self.ork = self.oom + 4, self.oom + 5
        self.ogd = self.oom + 6
        self.gs = 5 * n1 + 2
        self.lf = self.ogd + g * self.gs
        self.li = 2 + 2 * g
        # cache row
        self.cps, self.cph = 1, 1 + n1 * n1 + n1
        self.cpg = self.cph + n1 * n1 + n1
        self.cpe = self.cpg + nb * nb
        self.lc = self.cpe + m * nw
        self.lci = 2 + S
        # float sections
        sizes = ([N] * 5 + [n1] * 5 + [W] * 8 + [g] * 3
                 + [max(n, 1), g, max(n, 1), N, N_POLY, N_PVEC * n1])
        off = N_FHEAD
        self.fvec = []
        for sz in sizes:
            self.fvec.append(off)
            off += sz
        self.fxs, self.ffl, self.fsg, self.fcmp, self.fpc, self.fpv = self.fvec[-6:]
        self.fmf = off
        self.fcf = self.fmf + cap * self.lf
        self.frf = self.fcf + cap * S * self.lc
        self.nf = self.frf + rcap * (N * N + N)
        # int sections
        self.iinfo = N_IHEAD
        self.icnt = self.iinfo + 3
        self.ivis = self.icnt + 4
        self.ibits = self.ivis + 65
        self.imi = self.ibits + 64
        self.ici = self.imi + cap * self.li
        self.iri = self.ici + cap * self.lci
        self.lri = 4 + N
        self.ni = self.iri + rcap * self.lri
        self.W = W

    def allocate(self):
        F = np.zeros(self.nf)
        I = np.zeros(self.ni, dtype=np.int64)
        I[I_N:I_S + 1] = (self.n, self.m, self.n1, self.nw, self.nb, self.gmax, self.W, self.S)
        I[I_OM:I_LF + 1] = (self.om, self.og, self.oom, self.onm, self.ong, self.ogd, self.gs,
                            self.lf)
        I[I_CPS:I_LCI + 1] = (self.cps, self.cph, self.cpg, self.cpe, self.lc, self.li, self.lci)
        I[I_FX:I_FDA + 1] = self.fvec[:-6]
        I[I_OAL], I[I_FXS], I[I_FFL], I[I_FSG], I[I_FCMP], I[I_ONK], I[I_FPC], I[I_FPV] = (
            self.oal, self.fxs, self.ffl, self.fsg, self.fcmp, self.onk, self.fpc, self.fpv)
        I[I_FMF], I[I_FCF], I[I_FRF] = self.fmf, self.fcf, self.frf
        I[I_ORK], I[I_LRI] = self.ork, self.lri
        I[I_IINFO:I_IRI + 1] = (self.iinfo, self.icnt, self.ivis, self.ibits, self.imi,
                                self.ici, self.iri)
        return F, I

    # views used by the Python side to fill the tables
    def MF(self, F):
        return F[self.fmf:self.fcf].reshape(self.cap, self.lf)

    def MI(self, I):
        return I[self.imi:self.ici].reshape(self.cap, self.li)

    def CI(self, I):
        return I[self.ici:self.iri].reshape(self.cap, self.lci)

    def RF(self, F):
        return F[self.frf:self.nf].reshape(self.rcap, self.N * self.N + self.N)

    def RI(self, I):
        return I[self.iri:self.ni].reshape(self.rcap, self.lri)

    def x(self, F, which):
        """State vector ``which`` in ("cur", "pend")."""
        o = self.fvec[0 if which == "cur" else 1]
        return F[o:o + self.N]

    def xscale(self, F):
        """Running max ``|x_i|`` of the dynamic states (guard noise floors)."""
        return F[self.fxs:self.fxs + self.n]

    def xnoise(self, F):
        """Noise of each dynamic state at the last commit or event."""
        return F[self.fsg:self.fsg + self.n]

    def xcomp(self, F):
        """Compensation (low-order part) of the state sums, Kahan style."""
        return F[self.fcmp:self.fcmp + self.N]

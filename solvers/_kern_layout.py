"""Memory layout of the exact engine: everything the hot loop touches lives in
one float64 array ``F`` and one int64 array ``I``.

Why: numba reference-counts every array handed to a function (atomically),
and the per-interval work is only a few hundred flops, so passing a dozen
arrays through a few calls per interval would cost more than the physics.
With two arrays the bookkeeping stays negligible.

``I`` starts with fixed slots (state, parameters, dimensions, offsets);
``F`` with the float state. Then come work vectors and the tables:

* mode ``mi``: floats at ``I[I_FMF] + mi * I[I_LF]`` -- ``M`` (n1 x n1, row
  major, at +OM), the generator ``G`` of ``[vech(y y^T), E]`` (nb x nb, +OG),
  the fastest oscillation (+OOM), ``||M||_1`` (+ONM), ``||G||_1`` (+ONG), the
  power of two ``alpha`` the integrand rows of ``G`` are scaled by (+OAL: the
  ``E`` part of ``[w, E]`` propagated with this ``G`` is ``alpha E``), then per guard ``j`` at ``+OGD + j*GS``: ``G0 = [c, d]``, ``G1 = G0 M``,
  ``G2 = G1 M``, ``|G0|``, ``|G0||M|`` (n1 each) and ``sum|c|``; ints at
  ``I[I_IMI] + mi * I[I_LI]``: ``[key, n_guards, dir_0, switch_0, ...]``.
* cache slot ``(mi, s)``: floats at ``I[I_FCF] + (mi*S + s) * I[I_LC]`` --
  ``h``, ``expm(M h/nsub)`` (+CPS) and ``expm(M h)`` (+CPH) in increment form
  (``S`` then the row flags ``f``, ``exp @ y = f * y + S @ y``: see
  :func:`solvers._linalg.expm2_inc_nb`), ``expm(G h/nsub)`` (+CPG), energy rows
  of ``expm(G h)`` (+CPE); ints at
  ``I[I_ICI] + mi * (2 + S)``: ``[count, next, nsub_0, ...]``.
* reset ``ri``: floats ``[R (N x N), r (N)]`` at ``I[I_FRF] + ri * (N*N + N)``,
  ints ``[old key, new key, is_identity]`` at ``I[I_IRI] + 3 ri``.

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
# added later: mode-row offset of alpha; running max |x| (n), per-guard noise floors (gmax),
# noise of each state at the last commit/event (n), compensation of the state sums (N)
I_OAL, I_FXS, I_FFL, I_FSG, I_FCMP = range(84, 89)
N_IHEAD = 89
# ---- fixed float slots ----
# F_RELX: guard noise per unit of a state's running max |x|; F_DT: time resolution
F_T, F_TPEND, F_TEND, F_MAXSTEP, F_REL, F_ATOL, F_ZWIN, F_RELX, F_DT = range(9)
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
        self.ogd = self.oom + 4
        self.gs = 5 * n1 + 1
        self.lf = self.ogd + g * self.gs
        self.li = 2 + 2 * g
        # cache row
        self.cps, self.cph = 1, 1 + n1 * n1 + n1
        self.cpg = self.cph + n1 * n1 + n1
        self.cpe = self.cpg + nb * nb
        self.lc = self.cpe + m * nw
        self.lci = 2 + S
        # float sections
        sizes = [N] * 5 + [n1] * 5 + [W] * 8 + [g] * 3 + [max(n, 1), g, max(n, 1), N]
        off = N_FHEAD
        self.fvec = []
        for sz in sizes:
            self.fvec.append(off)
            off += sz
        self.fxs, self.ffl, self.fsg, self.fcmp = self.fvec[-4:]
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
        self.ni = self.iri + rcap * 3
        self.W = W

    def allocate(self):
        F = np.zeros(self.nf)
        I = np.zeros(self.ni, dtype=np.int64)
        I[I_N:I_S + 1] = (self.n, self.m, self.n1, self.nw, self.nb, self.gmax, self.W, self.S)
        I[I_OM:I_LF + 1] = (self.om, self.og, self.oom, self.onm, self.ong, self.ogd, self.gs,
                            self.lf)
        I[I_CPS:I_LCI + 1] = (self.cps, self.cph, self.cpg, self.cpe, self.lc, self.li, self.lci)
        I[I_FX:I_FDA + 1] = self.fvec[:-4]
        I[I_OAL], I[I_FXS], I[I_FFL], I[I_FSG], I[I_FCMP] = (self.oal, self.fxs, self.ffl,
                                                             self.fsg, self.fcmp)
        I[I_FMF], I[I_FCF], I[I_FRF] = self.fmf, self.fcf, self.frf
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
        return I[self.iri:self.ni].reshape(self.rcap, 3)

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

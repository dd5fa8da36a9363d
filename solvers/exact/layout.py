"""Memory layout of the exact engine: everything the hot loop touches lives in
one float64 array ``F`` and one int64 array ``I``, laid out from the tables below.

Why: numba reference-counts every array handed to a function (atomically),
and the per-interval work is only a few hundred flops, so passing a dozen
arrays through a few calls per interval would cost more than the physics.
With two arrays, seen as raw pointers inside the kernel
(:func:`solvers.exact.kmath.raw`: no owner, no negative-index fix-up), the
bookkeeping is gone.

Each table names its slots in order; the module defines ``I_<NAME>`` (int
slots: the kernel's state, its parameters, the dimensions, and the offsets
of every section and row field) and ``F_<NAME>`` (float slots), so no
offset is ever written by hand. :class:`Layout` computes the offsets for
given sizes and ``dump`` prints a filled ``F``/``I`` by name, for debugging.

Sections (dimensions: ``n`` states, ``m`` energy integrals, ``N = n + m``,
``n1 = n + 1``, ``nw = n1 (n1 + 1) / 2`` products ``vech(y y^T)`` of ``y = [x, 1]``,
``nb = nw + m``, ``nw4`` products of degree 4 of ``y``, ``kt`` tracked signals,
``g`` guards per mode):

* mode ``mi``: floats at ``I[I_FMF] + mi * I[I_LF]`` (fields ``MODE_ROW``), ints at
  ``I[I_IMI] + mi * I[I_LI]``: ``[key, n_guards, dir_0, switch_0, ..., n_affine, n_quad,
  memo]`` (tracked signals: ``n_affine`` rows over ``y``, then ``n_quad`` over
  ``vech(y y^T)``; ``memo``: ``MEMO`` pairs ``(forced key + 1, selected key)`` of the last
  events from this mode, 0 when empty);
* cache slot ``(mi, s)``: floats at ``I[I_FCF] + (mi*S + s) * I[I_LC]`` (``CACHE_ROW``),
  ints at ``I[I_ICI] + mi * (2 + S)``: ``[count, next, nsub_0, ...]``;
* statistics of mode ``mi`` over the window: floats at ``I[I_FST] + mi * I[I_LST]``
  (``STATS_ROW``);
* reset ``ri``: floats ``[R (N x N), r (N)]`` at ``I[I_FRF] + ri * (N*N + N)``, ints
  ``[old key, new key, is_identity, k, rows...]`` at ``I[I_IRI] + ri * I[I_LRI]``.

Examples
--------
>>> lay = Layout(n=2, m=1, gmax=2, cap=4, rcap=2)
>>> F, I = lay.allocate()
>>> int(I[I_N]), int(I[I_NB]), F.size == lay.nf
(2, 7, True)
>>> "I_OTR" in dump(F, I)
True
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

# ---- int slots: (name, what it holds) ----
INT_SLOTS = (
    # kernel state
    ("MODE", "index of the mode in force"), ("K", "next schedule entry"),
    ("PEND", "pending event kind (P_*)"), ("PEND_SW", "switch of the pending event"),
    ("PEND_OLD", "mode index before the pending event"),
    ("PEND_FORCED", "key the pending event forces"), ("NEED_A", "request argument"),
    ("NEED_B", "request argument"), ("NEED_C", "request argument"), ("NS", "samples written"),
    ("NE", "events written"), ("NR", "resets written"), ("NLOC", "guard crossings located"),
    ("NSW", "mode switches"), ("NSTEPS", "propagation steps"), ("NEXPM", "exponentials"),
    ("HITS", "propagator cache hits"), ("TEV", "next t_eval point"),
    ("ZPOS", "chattering ring position"), ("ZCNT", "events in the ring"),
    ("FULL", "1: the interval starts at a schedule entry (cacheable)"),
    ("NMODES", "modes in the table"), ("NRES", "resets in the table"),
    ("FINAL", "1: the final sample is written"),
    ("FRESH", "1: F[I_FSA:] holds the guard values of the selection at the current state"),
    ("PVK", "Taylor vectors at FPV (0: none; F_PVA is their sub-step start)"),
    ("SNAP", "bit 1: window-start snapshot taken, bit 2: window-end snapshot taken"),
    ("SNAPM0", "mode index at the window-start snapshot"),
    ("SNAPM1", "mode index at the window-end snapshot"),
    ("TRK", "mode whose tracked signals were last evaluated at the current state (-1: none)"),
    # parameters
    ("CTRL", "mask of the controlled switches"), ("AUTO", "mask of the autonomous switches"),
    ("NSUBMIN", "sub-steps of a scan"), ("MAXEV", "max events"),
    ("USETEV", "1: sample at t_eval, 0: at interval ends and events"),
    ("RESETMODE", "1: resets exist"), ("STATS", "1: window statistics"),
    # dimensions and row lengths
    ("N", "states n"), ("M", "energy integrals m"), ("N1", "n + 1"), ("NW", "products nw"),
    ("NB", "nw + m"), ("GMAX", "guards per mode"), ("W", "work vector length"),
    ("S", "cache slots per mode"), ("NW4", "degree-4 products (0: none)"),
    ("KT", "tracked signals per mode"), ("LF", "mode row length"),
    ("LI", "int mode row length"), ("LC", "cache row length"), ("LCI", "int cache row length"),
    ("LST", "stats row length"), ("GS", "guard block length"),
    ("LRI", "int reset entry length"),
)
# ---- float slots ----
FLOAT_SLOTS = (
    ("T", "time"), ("TPEND", "time of the pending event"), ("TEND", "end of the run"),
    ("MAXSTEP", "longest interval"), ("REL", "relative guard tolerance"),
    ("ATOL", "absolute guard tolerance (kept for the record: guards are scale-aware)"),
    ("ZWIN", "chattering window"), ("RELX", "state noise per unit of its running max |x|"),
    ("DT", "time resolution"), ("PVA", "sub-step start of the Taylor vectors"),
    ("WA", "window start"), ("WB", "window end"),
)
# ---- fields of a mode row (floats): (name, what, size) ----
MODE_ROW = (
    ("OM", "M = [[A, b], [0, 0]], row major", lambda d: d.n1 * d.n1),
    ("OG", "generator G of [vech(y y^T), E], integrand rows scaled by alpha",
     lambda d: d.nb * d.nb),
    ("OOM", "fastest oscillation of A", lambda d: 1), ("ONM", "||M||_1", lambda d: 1),
    ("ONG", "||G||_1", lambda d: 1),
    ("OAL", "alpha: the E part of [w, E] propagated with G is alpha E", lambda d: 1),
    ("ONK", "||K||_1 of the products' block of G", lambda d: 1),
    ("ORK", "number of nonzero rows of M (>= its rank)", lambda d: 1),
    ("OLAM", "largest |eigenvalue| of A", lambda d: 1),
    ("OMB", "M balanced: D^-1 M D (the points of the statistics' searches)",
     lambda d: d.n1 * d.n1),
    ("ONMB", "its 1-norm", lambda d: 1), ("ODB", "the state's balancing scales D",
                                          lambda d: d.n1),
    ("OK2", "generator of the products, balanced: Dw^-1 K Dw", lambda d: d.nw * d.nw),
    ("ONK2", "its 1-norm", lambda d: 1),
    ("OD2", "the products' balancing scales Dw", lambda d: d.nw),
    ("OK4", "generator of the degree-4 products, balanced", lambda d: d.nw4 * d.nw4),
    ("ONK4", "its 1-norm", lambda d: 1),
    ("OD4", "their balancing scales", lambda d: d.nw4),
    ("OTA", "tracked signals affine in the state: rows over y", lambda d: d.kt * d.n1),
    ("OTAD", "their rates in the mode: rows over y", lambda d: d.kt * d.n1),
    ("OTR", "tracked quadratic signals: rows over vech(y y^T)", lambda d: d.kt * d.nw),
    ("OTD", "their rates in the mode, rows over vech(y y^T)", lambda d: d.kt * d.nw),
    ("OGD", "guards: [G0, G1, G2, |G0|, |G0||M|, moves, sum |c_i|] each",
     lambda d: d.g * d.gs),
    ("OEIG", "1: the balanced M = V diag(lam) V^-1, M triangular after a permutation and V "
             "well conditioned (stiff stretches are then exact in closed form)", lambda d: 1),
    ("OLV", "the eigenvalues lam (M's diagonal, exactly)", lambda d: d.n1),
    ("OEV", "D V: from the eigen coordinates to the state's", lambda d: d.n1 * d.n1),
    ("OEW", "V^-1 D^-1: from the state's coordinates to the eigen ones", lambda d: d.n1 * d.n1),
    ("OE2", "lift(V, 2): the balanced products from the eigen products", lambda d: d.nw * d.nw),
    ("OE2I", "lift(V^-1, 2)", lambda d: d.nw * d.nw),
    ("OMU2", "the eigen products' exponents (sums of two eigenvalues)", lambda d: d.nw),
    ("OE4", "lift(V, 4) (the degree-4 products)", lambda d: d.nw4 * d.nw4),
    ("OE4I", "lift(V^-1, 4)", lambda d: d.nw4 * d.nw4),
    ("OMU4", "their exponents", lambda d: d.nw4),
)
# ---- fields of a cache row (floats) ----
CACHE_ROW = (
    ("CH", "interval length h", lambda d: 1),
    ("CPS", "expm(M h/nsub), increment form (S then row flags)",
     lambda d: d.n1 * d.n1 + d.n1),
    ("CPH", "expm(M h), increment form", lambda d: d.n1 * d.n1 + d.n1),
    ("CPG", "expm(G h/nsub)", lambda d: d.nb * d.nb),
    ("CPE", "energy rows of expm(G h), unscaled, by column ([p * m + r])",
     lambda d: d.m * d.nw),
    ("CAE", "energies: sum of vech(y0 y0^T) over the slot's intervals since the energies "
            "were last brought up to date (its last entry counts them)", lambda d: d.nw),
    ("CA1", "window: sum of vech(y0 y0^T) over the slot's intervals", lambda d: d.nw),
    ("CA4", "window: sum of the degree-4 products of y0", lambda d: d.nw4),
    ("CBULK", "1: one sub-step resolves the slot's stretch (statistics in bulk)",
     lambda d: 1),
    ("CBN", "window intervals buffered", lambda d: 1),
    ("CBY", "buffer: their start times, then each component of y0 (BCAP each)",
     lambda d: (d.n1 + 1) * BCAP),
)
# ---- fields of a statistics row (floats, one per mode) ----
STATS_ROW = (
    ("SM1", "window integral of vech(y y^T) in the mode, then its compensation",
     lambda d: 2 * d.nw),
    ("SM4", "window integral of the degree-4 products, then its compensation",
     lambda d: 2 * d.nw4),
    ("SMIN", "min of each tracked signal", lambda d: d.kt),
    ("SMAX", "max of each tracked signal", lambda d: d.kt),
    ("STMIN", "time of the min", lambda d: d.kt), ("STMAX", "time of the max", lambda d: d.kt),
    ("STF", "first time in the mode within the window (NaN: not yet)", lambda d: 1),
)
# ---- float sections, in order ----
F_SECTIONS = (
    ("FX", "current state [x, E]", lambda d: d.N),
    ("FXP", "state at the pending event", lambda d: d.N),
    ("FXQ", "state after a reset", lambda d: d.N), ("FXC", "selection scratch", lambda d: d.N),
    ("FZ", "step scratch", lambda d: d.N),
    ("FY0", "y0 = [x0, 1]", lambda d: d.n1), ("FYA", "scan: y at a sub-step start", lambda d: d.n1),
    ("FYB", "scan: y at a sub-step end", lambda d: d.n1),
    ("FYBUF", "root refinement y", lambda d: d.n1), ("FYS", "scratch y", lambda d: d.n1),
    ("FWV", "work", lambda d: d.W), ("FWV2", "work", lambda d: d.W),
    ("FW1", "work", lambda d: d.W), ("FW2", "work", lambda d: d.W),
    ("FS0", "work", lambda d: d.W), ("FS1", "work", lambda d: d.W),
    ("FS2", "work", lambda d: d.W), ("FS3", "work", lambda d: d.W),
    ("FTH", "guard thresholds", lambda d: d.g),
    ("FSA", "guard values at a sub-step start", lambda d: d.g),
    ("FDA", "guard rates at a sub-step start", lambda d: d.g),
    ("FXS", "running max |x_i|", lambda d: max(d.n, 1)),
    ("FFL", "guard noise floors", lambda d: d.g),
    ("FSG", "state noise at the last event", lambda d: max(d.n, 1)),
    ("FCMP", "compensation of the state sums (Kahan)", lambda d: d.N),
    ("FPC", "a guard's Taylor coefficients", lambda d: N_POLY),
    ("FPV", "Taylor vectors of y on a crossing's sub-step", lambda d: N_PVEC * d.n1),
    ("FPR", "bulk statistics: a slot's propagator expm(M h)", lambda d: d.n1 * d.n1),
    ("FTDR", "tracked signals' rates at two sub-step points", lambda d: 2 * max(d.kt, 1)),
    ("FBC", "bulk statistics: a row's four coefficient vectors", lambda d: 4 * d.nw),
    ("FBV", "bulk statistics: a row's values and rates at the buffered starts and ends",
     lambda d: 4 * BCAP),
    ("FBT", "bulk statistics: the quadratic forms' map through expm(M h)",
     lambda d: d.nw * d.nw),
    ("FEZ", "eigen coordinates scratch", lambda d: d.W),
    ("FSNAP0", "state at the window start (left limit)", lambda d: d.N),
    ("FSNAP1", "state at the window end (left limit)", lambda d: d.N),
    ("FMF", "mode rows", lambda d: d.cap * d.LF),
    ("FCF", "cache rows", lambda d: d.cap * d.S * d.LC),
    ("FST", "statistics rows", lambda d: d.cap * d.LST),
    ("FRF", "reset maps", lambda d: d.rcap * (d.N * d.N + d.N)),
)
# ---- int sections ----
I_SECTIONS = (
    ("IINFO", "selection results", lambda d: 3), ("ICNT", "scan sub-step counters", lambda d: 4),
    ("IVIS", "selection: keys visited", lambda d: 65),
    ("IBITS", "selection: switch bits", lambda d: 64),
    ("IMI", "int mode rows", lambda d: d.cap * d.LI),
    ("ICI", "int cache rows", lambda d: d.cap * d.LCI),
    ("IRI", "int reset entries", lambda d: d.rcap * d.LRI),
)

N_POLY = 3 * 33         # 3 derivative orders x (KP + 1) terms, see solvers.exact.roots
BCAP = 128              # window intervals buffered per cache slot (statistics in bulk)
N_PVEC = 35             # Taylor vectors kept (KP + 3)
CACHE_SLOTS = 4
MEMO = 4                # events remembered per mode: (forced key, consistent key selected)

_ROW_TABLES = (MODE_ROW, CACHE_ROW, STATS_ROW)
_NAMES = ([name for name, _ in INT_SLOTS] + [f[0] for t in _ROW_TABLES for f in t] +
          [s[0] for s in F_SECTIONS] + [s[0] for s in I_SECTIONS])
for _i, _name in enumerate(_NAMES):
    globals()[f"I_{_name}"] = _i
N_IHEAD = len(_NAMES)
for _i, (_name, _) in enumerate(FLOAT_SLOTS):
    globals()[f"F_{_name}"] = _i
N_FHEAD = len(FLOAT_SLOTS)


def _size(size, dims):
    return int(size(dims))


class Layout:
    """Offsets of every section for given sizes; ``allocate`` builds ``F, I``.

    Field offsets inside the rows are attributes in lower case (``lay.om``,
    ``lay.cpe``, ``lay.smin``...); section bases likewise (``lay.fmf``...).
    """

    def __init__(self, n, m, gmax, cap, rcap, nw4=0, kt=0):
        gmax = max(gmax, 1)
        self.n, self.m, self.gmax, self.cap, self.rcap = n, m, gmax, cap, rcap
        n1 = n + 1
        nw = n1 * (n1 + 1) // 2
        nb = nw + m
        N = n + m
        g = max(gmax, 1)
        self.n1, self.nw, self.nb, self.N, self.S = n1, nw, nb, N, CACHE_SLOTS
        self.nw4, self.kt = nw4, kt
        self.W = max(nb, N, nw4) + 1
        self.gs = 5 * n1 + 2
        dims = SimpleNamespace(n=n, m=m, N=N, n1=n1, nw=nw, nb=nb, nw4=nw4, kt=kt, g=g,
                               gs=self.gs, W=self.W, S=CACHE_SLOTS, cap=cap, rcap=rcap,
                               N_POLY=N_POLY, N_PVEC=N_PVEC)
        for table, length in ((MODE_ROW, "lf"), (CACHE_ROW, "lc"), (STATS_ROW, "lst")):
            off = 0
            for name, _, size in table:
                setattr(self, name.lower(), off)
                off += _size(size, dims)
            setattr(self, length, off)
            setattr(dims, length.upper(), off)
        self.li = 4 + 2 * g + 2 * MEMO
        self.lci = 2 + CACHE_SLOTS
        self.lri = 4 + N
        dims.LI, dims.LCI, dims.LRI = self.li, self.lci, self.lri
        off = N_FHEAD
        self.fvec = []
        for name, _, size in F_SECTIONS:
            setattr(self, name.lower(), off)
            self.fvec.append(off)
            off += _size(size, dims)
        self.nf = off
        off = N_IHEAD
        for name, _, size in I_SECTIONS:
            setattr(self, name.lower(), off)
            off += _size(size, dims)
        self.ni = off
        self._dims = dims

    def allocate(self):
        F = np.zeros(self.nf)
        I = np.zeros(self.ni, dtype=np.int64)
        vals = dict(N=self.n, M=self.m, N1=self.n1, NW=self.nw, NB=self.nb, GMAX=self.gmax,
                    W=self.W, S=self.S, NW4=self.nw4, KT=self.kt, LF=self.lf, LI=self.li,
                    LC=self.lc, LCI=self.lci, LST=self.lst, GS=self.gs, LRI=self.lri)
        for name, v in vals.items():
            I[globals()[f"I_{name}"]] = v
        for table in _ROW_TABLES:
            for name, _, _ in table:
                I[globals()[f"I_{name}"]] = getattr(self, name.lower())
        for name, _, _ in F_SECTIONS + I_SECTIONS:
            I[globals()[f"I_{name}"]] = getattr(self, name.lower())
        return F, I

    # views used by the Python side to fill and read the tables
    def MF(self, F):
        return F[self.fmf:self.fcf].reshape(self.cap, self.lf)

    def MI(self, I):
        return I[self.imi:self.ici].reshape(self.cap, self.li)

    def CF(self, F):
        return F[self.fcf:self.fst].reshape(self.cap, self.S, self.lc)

    def CI(self, I):
        return I[self.ici:self.iri].reshape(self.cap, self.lci)

    def ST(self, F):
        return F[self.fst:self.frf].reshape(self.cap, self.lst)

    def RF(self, F):
        return F[self.frf:self.nf].reshape(self.rcap, self.N * self.N + self.N)

    def RI(self, I):
        return I[self.iri:self.ni].reshape(self.rcap, self.lri)

    def x(self, F, which):
        """State vector ``which`` in ("cur", "pend", "snap0", "snap1")."""
        o = {"cur": self.fx, "pend": self.fxp, "snap0": self.fsnap0, "snap1": self.fsnap1}[which]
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


def dump(F, I) -> str:
    """The named slots of a filled ``F``/``I`` (debugging aid)."""
    lines = [f"I_{name:<12} {int(I[i]):>12}  {what}" for i, (name, what) in enumerate(INT_SLOTS)]
    k = len(INT_SLOTS)
    for name in _NAMES[k:]:
        lines.append(f"I_{name:<12} {int(I[globals()['I_' + name]]):>12}  (offset)")
    lines += [f"F_{name:<12} {float(F[i])!r:>24}  {what}"
              for i, (name, what) in enumerate(FLOAT_SLOTS)]
    return "\n".join(lines)

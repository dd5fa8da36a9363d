"""State-space averaging of a PWM-switched system (arrays and callables only).

Middlebrook and Cuk (IEEE PESC 1976, "A general unified approach to modelling
switching-converter power stages"): over one PWM period the controlled switches
go through *phases*, each a combination of their states held for a fraction
``w_j`` of the period. With the ripple neglected, the state obeys the
duty-weighted combination of the phases' mode equations,

    dx/dt = sum_j w_j f_j(x),

where ``f_j`` is the mode in force during phase ``j``: its controlled switches
from the phase, its autonomous ones (diodes) as consistent-mode selection finds
them at the averaged state. The averaged system is again a :class:`HybridSystem`:
its switches are the autonomous ones, once per phase (``D@1``, ``D@2``, ...), and
its modes are *patterns* (one conduction state per phase). A pattern holds while
every phase's guards hold at the averaged state, which is continuous conduction
(CCM) in each phase. Everything a mode carries is averaged with the same weights:
the energy integrands (so the averaged model's own ledger balances exactly, as
each mode's does: the storage function is the same in every mode), the affine
form, the quadratic forms of the statistics and the observed signals.

Examples
--------
>>> pwm_phases([{"kind": "pwm", "frequency": 1e3, "duty": 0.25, "phase": 0.0}])
[((True,), 0.25), ((False,), 0.75)]
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .hybrid import Guard, HybridSystem, Mode

__all__ = ["pwm_phases", "pwm_period", "averaged_system", "AveragedLayout", "AveragedPattern",
           "AveragingWarning"]


class AveragingWarning(UserWarning):
    """The averaged model cannot represent something the switched one does."""


def pwm_period(settings) -> float:
    """The common period of PWM switch settings (see :func:`pwm_phases`)."""
    pwm_phases(settings)                      # the checks
    return 1.0 / float(settings[0]["frequency"]) if settings else np.inf


def pwm_phases(settings):
    """The phases of one period of PWM switches: ``[(states, weight), ...]``.

    Parameters
    ----------
    settings : list of dict
        One per controlled switch, in index order: ``kind`` ``"pwm"`` with
        ``frequency``, ``duty`` (in [0, 1]) and ``phase`` (in periods).

    Returns
    -------
    list of (tuple of bool, float)
        Each combination of the switches' states and the fraction of the period
        it holds (combinations that never occur are left out; weights sum to 1).

    Raises
    ------
    ValueError
        A switch that is not PWM, or PWM switches of different frequencies.

    Examples
    --------
    Two switches in quadrature, duty 0.5: four quarter-period phases.

    >>> s = [{"kind": "pwm", "frequency": 50.0, "duty": 0.5, "phase": 0.0},
    ...      {"kind": "pwm", "frequency": 50.0, "duty": 0.5, "phase": 0.25}]
    >>> [(k, round(w, 12)) for k, w in pwm_phases(s)]
    [((True, False), 0.25), ((True, True), 0.25), ((False, True), 0.25), ((False, False), 0.25)]
    """
    if not settings:
        return [((), 1.0)]
    for s in settings:
        if s.get("kind") != "pwm":
            raise ValueError("averaging needs PWM switches: a 'table' switch has no period")
    f0 = float(settings[0]["frequency"])
    if any(not math.isclose(float(s["frequency"]), f0, rel_tol=1e-12) for s in settings):
        raise ValueError("averaging needs one PWM period: the switches' frequencies differ")
    cuts = {0.0, 1.0}
    for s in settings:
        ph, d = float(s["phase"]) % 1.0, float(s["duty"])
        cuts.update({ph, (ph + d) % 1.0})
    cuts = sorted(cuts)
    acc: dict = {}
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        mid = 0.5 * (a + b)
        key = tuple(bool((mid - float(s["phase"])) % 1.0 < float(s["duty"])) for s in settings)
        acc[key] = acc.get(key, 0.0) + (b - a)
    return list(acc.items())


class AveragedLayout:
    """How the averaged system's keys map to the switched system's.

    The averaged switches are, per phase ``j`` (numbered from 1) and autonomous switch
    ``D``: ``D@j``, "D conducts in phase j", then ``D@j:dcm``, "D conducts in phase j
    but its current reaches zero inside it" (discontinuous conduction).

    Parameters
    ----------
    controlled : sequence of bool
        The switched system's controlled switches.
    phases : list of (tuple of bool, float)
        From :func:`pwm_phases`.
    period : float
        The PWM period (s).
    """

    def __init__(self, controlled, phases, period):
        self.controlled = np.asarray(controlled, dtype=bool).reshape(-1)
        self.phases = [(tuple(bool(v) for v in k), float(w)) for k, w in phases if w > 0.0]
        self.period = float(period)
        self.ctrl = [i for i, c in enumerate(self.controlled) if c]
        self.auto = [i for i, c in enumerate(self.controlled) if not c]
        self.n_conduction = len(self.auto) * len(self.phases)
        self.n_switches = 2 * self.n_conduction

    def index(self, phase, switch):
        """The averaged switch ``D@j`` of the autonomous ``switch`` in ``phase``."""
        return phase * len(self.auto) + self.auto.index(switch)

    def dcm_index(self, phase, switch):
        """The averaged switch ``D@j:dcm``."""
        return self.n_conduction + self.index(phase, switch)

    def phase_keys(self, key):
        """The switched system's key in force in each phase of the averaged ``key``."""
        na, out = len(self.auto), []
        for j, (states, _) in enumerate(self.phases):
            full = [False] * self.controlled.size
            for i, v in zip(self.ctrl, states):
                full[i] = v
            for q, i in enumerate(self.auto):
                full[i] = bool(key[j * na + q])
            out.append(tuple(full))
        return out

    def dcm_flags(self, key):
        """``(phase, switch)`` pairs whose ``:dcm`` bit is set in ``key``."""
        return [(j, i) for j in range(len(self.phases)) for i in self.auto
                if key[self.dcm_index(j, i)]]

    def names(self, switch_names):
        """``D@1``, ``D@2``, ..., then ``D@1:dcm``, ``D@2:dcm``, ..."""
        cond = [f"{switch_names[i]}@{j + 1}" for j in range(len(self.phases)) for i in self.auto]
        return cond + [f"{c}:dcm" for c in cond]

    @property
    def weights(self):
        return [w for _, w in self.phases]


def _weighted(parts, weights):
    out = weights[0] * np.asarray(parts[0], dtype=float)
    for w, part in zip(weights[1:], parts[1:]):
        out = out + w * np.asarray(part, dtype=float)
    return out


class _Conduction:
    """Discontinuous conduction of one diode ``s`` in phase ``j`` of a two-phase period
    (Sun, Mitchell, Greuel, Krein, Bass, IEEE TPEL 16 (2001) 482-492, the full-order
    model): the current ``z = c . x + d`` it carries is triangular, rising from 0 in the
    other phase ``r`` (weight ``d1``), falling back to 0 after ``d2`` of phase ``j``,
    then 0 for the rest of it (``w_j - d2``, the diode off). With ``zbar`` the averaged
    current, ``z_pk = r1 d1 T`` (``r1``: its rate in phase ``r`` at the current ``z_pk/2``)
    and ``d2 = 2 zbar / z_pk - d1``; phases ``r`` and ``j`` see the current
    ``zbar / (d1 + d2)`` (their own mean), the idle part the current at which the diode-off
    mode holds it (its quasi-steady value, ~0 through the leakage)."""

    def __init__(self, layout, j, switch, m_r, m_j, m_idle, guard, coenergy=None):
        self.coenergy, self._slope = coenergy, None
        self.r = 1 - j
        self.j, self.switch = j, switch
        self.m_r, self.m_j, self.m_idle = m_r, m_j, m_idle
        if guard.c is None:
            raise ValueError("discontinuous conduction needs affine diode guards")
        c = np.asarray(guard.c, dtype=float)
        k = int(np.argmax(np.abs(c)))
        rest = np.abs(np.delete(c, k))
        if c[k] == 0.0 or (rest.size and rest.max() > 1e-3 * abs(c[k])):
            raise ValueError("discontinuous conduction needs each diode's current to be one "
                             "storage's flow, up to leakage (its guard over one state)")
        self.c, self.d = c, float(guard.d)
        self.k, self.ck = k, float(c[k])
        self.d1 = layout.phases[self.r][1]
        self.wj = layout.phases[j][1]
        self.T = layout.period

    def coenergy_steps(self, t, ys, x):
        """``dH/dx_k`` at each of ``ys`` less at ``x`` (they differ in ``x_k`` only): with
        ``coenergy`` for any storage law (its slope taken once when the law is linear
        there: three points on a line), else ``|c_k| (y_k - x_k)``, exact for a linear
        inductor whose flow the diode carries."""
        if self.coenergy is None:
            return [abs(self.ck) * float(y[self.k] - x[self.k]) for y in ys]
        if self._slope is None:
            h = max(abs(float(x[self.k])), 1e-9)
            probe = [np.array(x, dtype=float) for _ in range(3)]
            for i, y in enumerate(probe):
                y[self.k] += i * h
            c0, c1, c2 = self.coenergy(t, np.column_stack(probe), self.k)
            linear = abs(c2 - 2.0 * c1 + c0) <= 1e-9 * (abs(c1 - c0) + 1e-300)
            self._slope = (c1 - c0) / h if linear else np.nan
        if np.isfinite(self._slope):
            return [self._slope * float(y[self.k] - x[self.k]) for y in ys]
        co = self.coenergy(t, np.column_stack(list(ys) + [x]), self.k)
        return [float(c - co[-1]) for c in co[:-1]]

    def current(self, x):
        return float(self.c @ np.asarray(x, dtype=float)[:self.c.size]) + self.d

    def _with_z(self, x, z):
        """``x`` with its storage ``k`` set so that the current is ``z`` (others kept)."""
        y = np.array(x, dtype=float)
        y[self.k] += (z - self.current(x)) / self.ck
        return y

    def _rate(self, mode, t, x):
        return float(self.c @ np.asarray(mode.rhs(t, x), dtype=float)[:self.c.size])

    def d2(self, t, x):
        """The conduction interval's fraction of the period (clamped to the phase), the
        peak current, and the unclamped fraction."""
        zbar = self.current(x)
        rise = self.d1 * self.T
        # z_pk = r1(z_pk / 2) * rise, r1 the rate at the mean of the rise: with r1 affine in
        # the current (a linear circuit) the secant through two currents solves it exactly
        z0, z1 = 0.0, (abs(zbar) if abs(zbar) > 1e-12 else 1.0)
        r0 = self._rate(self.m_r, t, self._with_z(x, z0))
        r1 = self._rate(self.m_r, t, self._with_z(x, z1))
        slope = (r1 - r0) / (z1 - z0)
        den = 1.0 - 0.5 * slope * rise
        zpk = r0 * rise / den if den > 0.0 else np.inf
        if not zpk > 0.0:
            return self.wj, zpk, np.inf
        raw = 2.0 * zbar / zpk - self.d1
        return min(max(raw, 0.0), self.wj), zpk, raw

    def points(self, t, x):
        """``[(weight, mode, state), ...]`` whose weighted rates are the average."""
        d2, zpk, _ = self.d2(t, x)
        if d2 >= self.wj:
            return None                                   # continuous conduction
        zbar = self.current(x)
        xt = self._with_z(x, zbar / (self.d1 + d2)) if self.d1 + d2 > 0.0 else np.array(x)
        xi = self._with_z(x, 0.0)
        f0 = float(self.m_idle.rhs(t, xi)[self.k])
        if self.m_idle.jac is not None:
            slope = float(self.m_idle.jac(t, xi)[self.k, self.k])
            if slope != 0.0:
                xi[self.k] -= f0 / slope                  # where the idle mode holds it
        pts = [(self.d1, self.m_r, xt), (d2, self.m_j, xt)]
        if self.wj - d2 > 0.0:
            pts.append((self.wj - d2, self.m_idle, xi))
        return pts


class AveragedPattern:
    """One conduction pattern of the averaged system: its phases' modes, and where the
    averaged rates are evaluated (:meth:`points`)."""

    def __init__(self, layout, system, key, coenergy=None):
        self.layout, self.key = layout, tuple(bool(v) for v in key)
        self.phase_keys = layout.phase_keys(self.key)
        self.modes = [system.mode(k) for k in self.phase_keys]
        self.dcm = None
        flags = layout.dcm_flags(self.key)
        live = [(j, s) for j, s in flags if self.phase_keys[j][s]]
        self.rejected = set()
        if live and len(layout.phases) != 2:
            self.rejected = set(live)              # averaged for one PWM switch only
            live = []
        if live:
            j = live[0][0]
            m_j = self.modes[j]

            def storage(s):
                g = next(g for g in m_j.guards if g.switch == s)
                return -1 if g.c is None else int(np.argmax(np.abs(np.asarray(g.c, float))))
            k0 = storage(live[0][1])
            # one current at a time: diodes in series carrying it stop together; any other
            # flag is refused (its guard says so, and the selection clears it)
            group = [(jj, s) for jj, s in live if jj == j and storage(s) == k0]
            self.rejected = set(live) - set(group)
            off = list(self.phase_keys[j])
            for _, s in group:
                off[s] = False
            self.idle_key = tuple(off)
            guard = next(g for g in m_j.guards if g.switch == group[0][1])
            try:
                self.dcm = _Conduction(layout, j, group[0][1], self.modes[1 - j], m_j,
                                       system.mode(self.idle_key), guard, coenergy)
            except ValueError as err:          # refused: the pattern stays continuous
                self.rejected = set(live)
                warnings.warn(f"averaging: {err}; the averaged model keeps continuous "
                              "conduction there, which is wrong once the current reaches 0",
                              AveragingWarning, stacklevel=2)

    def points(self, t, x):
        pts = self.dcm.points(t, x) if self.dcm is not None else None
        if pts is None:
            pts = [(w, m, x) for w, m in zip(self.layout.weights, self.modes)]
        return pts

    def point_keys(self, t, x):
        """Like :meth:`points`, with the switched system's keys instead of the modes."""
        keys = {id(m): k for m, k in zip(self.modes, self.phase_keys)}
        if self.dcm is not None:
            keys[id(self.dcm.m_idle)] = self.idle_key
        return [(w, keys[id(m)], y) for w, m, y in self.points(t, x)]

    def point_columns(self, t, X):
        """The points of every column of ``X`` (states at times ``t``), grouped by the
        switched system's key: ``{key: (weights, states)}``, a weight per column (0 where
        the key is not a point of the column) and the states as columns."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        X = np.asarray(X, dtype=float).reshape(-1, t.size)
        if self.dcm is None:
            return {k: (np.full(t.size, w), X) for k, w in zip(self.phase_keys, self.layout.weights)}
        out: dict = {}
        for i in range(t.size):
            for w, key, y in self.point_keys(t[i], X[:, i]):
                if key not in out:
                    out[key] = (np.zeros(t.size), X.copy())
                out[key][0][i] += w
                out[key][1][:, i] = y
        return out

    def mode(self):
        """The :class:`Mode` of this pattern."""
        L, key, modes = self.layout, self.key, self.modes
        w = L.weights
        guards = [Guard(L.index(j, g.switch), g.fun, g.direction, c=g.c, d=g.d,
                        name=f"{g.name}@{j + 1}" if g.name else "")
                  for j, m in enumerate(modes) for g in m.guards]
        flags = set(L.dcm_flags(key))
        n = len(modes[0].affine[1]) if modes[0].affine is not None else None
        for j, (states, _) in enumerate(L.phases):
            for s in L.auto:
                guards += self._dcm_guards(j, s, (j, s) in flags, n)
        affine = quadratic = forms = jac = None
        if self.dcm is None:
            def rhs(t, x):
                return np.append(_weighted([m.rhs(t, x) for m in modes], w), 0.0)
            if all(m.jac is not None for m in modes):
                def jac(t, x):
                    J = _weighted([m.jac(t, x) for m in modes], w)
                    return np.pad(J, ((0, 1), (0, 1)))
            if all(m.affine is not None for m in modes):
                affine = (_weighted([m.affine[0] for m in modes], w),
                          _weighted([m.affine[1] for m in modes], w))
            if all(m.quadratic is not None for m in modes):
                Q, Lq, c = (_weighted([m.quadratic[k] for m in modes], w) for k in range(3))
                quadratic = (np.concatenate([Q, np.zeros((1,) + Q.shape[1:])]),
                             np.concatenate([Lq, np.zeros((1,) + Lq.shape[1:])]),
                             np.append(c, 0.0))
            if all(m.forms is not None for m in modes):
                forms = _weighted([m.forms for m in modes], w)
        else:
            dcm = self.dcm

            def rhs(t, x):
                pts = self.points(t, x)
                rates = [wk * np.asarray(m.rhs(t, y), dtype=float) for wk, m, y in pts]
                # the storage's co-energy at each point, against the averaged state's: the
                # power into what the averaged storage does not hold
                step = dcm.coenergy_steps(t, [y for _, _, y in pts], x)
                held = sum(s * v[dcm.k] for s, v in zip(step, rates))
                return np.append(sum(rates[1:], rates[0]), held)
        observe = None
        if all(m.observe is not None for m in modes) and \
                (self.dcm is None or self.dcm.m_idle.observe is not None):
            by_key = {**dict(zip(self.phase_keys, modes)),
                      **({self.idle_key: self.dcm.m_idle} if self.dcm is not None else {})}

            def observe(t, X):
                t = np.atleast_1d(np.asarray(t, dtype=float))
                acc = 0.0
                for k, (wk, Y) in self.point_columns(t, X).items():
                    acc = acc + wk * np.asarray(by_key[k].observe(t, Y), dtype=float)
                return acc
        return Mode(key, rhs, jac, tuple(guards), affine=affine, quadratic=quadratic,
                    forms=forms, observe=observe)

    def _dcm_guards(self, j, s, flag, n):
        """The guards of the ``D@j:dcm`` bit: set it when the current's ripple in phase
        ``j`` reaches zero; clear it when the conduction fills the phase again, or when
        the diode does not conduct in phase ``j`` at all."""
        L = self.layout
        b = L.dcm_index(j, s)
        conducting = self.phase_keys[j][s]
        if not conducting or (j, s) in self.rejected:
            if not flag:
                return []
            one = np.zeros(n) if n is not None else None
            return [Guard(b, lambda t, x: 1.0, +1, c=one, d=1.0, name=f"dcm@{j + 1}")]
        if len(L.phases) != 2:
            return []
        m_j, m_r = self.modes[j], self.modes[1 - j]
        guard = next((g for g in m_j.guards if g.switch == s), None)
        if guard is None or guard.c is None:
            return []
        if m_r.affine is None:
            if not flag:
                return []                   # nonlinear: continuous conduction only
            dcm = self.dcm

            def filled(t, x):
                return dcm.d2(t, x)[2] - dcm.wj
            return [Guard(b, filled, +1, name=f"ccm@{j + 1}")]
        # the current z = c.x + d returns to zero before the phase ends when its rise in the
        # other phase, r1 d1 T (r1 = c.(A_r x + b_r), at the mean current), exceeds 2z: the
        # boundary d2 = w_j of the discontinuous model, exactly. Entering and leaving are
        # this one affine guard and its negation, so that the selection never meets a gap
        c, d = np.asarray(guard.c, dtype=float), float(guard.d)
        A, bb = m_r.affine
        rise = L.phases[1 - j][1] * L.period
        sign = -1.0 if flag else 1.0
        cg = sign * (rise * (c @ A) - 2.0 * c)
        dg = sign * (rise * float(c @ bb) - 2.0 * d)
        return [Guard(b, lambda t, x, cg=cg, dg=dg: float(cg @ x[:cg.size] + dg), +1,
                      c=cg, d=dg, name=f"{'ccm' if flag else 'dcm'}@{j + 1}")]


def averaged_system(system, phases, period, coenergy=None):
    """The state-space averaged system of ``system`` over its PWM ``phases``.

    Parameters
    ----------
    system : HybridSystem
        The switched system (its schedule is ignored: the phases replace it).
    phases : list of (tuple of bool, float)
        From :func:`pwm_phases` of its controlled switches.
    period : float
        Their PWM period.
    coenergy : callable, optional
        ``coenergy(t, X, k)``: ``dH/dx_k`` at the columns of ``X``, the co-energy
        variable of the storage of dynamic state ``k`` (the ledger of discontinuous conduction; default: a linear
        inductor's, from the diode guard).

    Returns
    -------
    HybridSystem
        No controlled switches and no schedule; its switches are ``layout.names``. One
        more state than ``system``, last: the energy the averaged states do not hold in
        discontinuous conduction (the ripple's; its rate is 0 in continuous conduction).
        ``averaged.layout`` is the :class:`AveragedLayout`, ``averaged.pattern(key)`` the
        :class:`AveragedPattern` of a key.

    Notes
    -----
    The averaged system has no resets: it keeps one state vector through the period.
    A switched system whose mode changes reset the state (a storage slaved in some modes
    and free in others) is averaged as if they did not; resets that only re-project
    storages slaved alike in every mode (a linkage's inertias) change nothing.

    Examples
    --------
    An RL circuit driven by a PWM switch: the average is the RL circuit under
    ``duty * V``.

    >>> A, on, off = np.array([[-2.0]]), np.array([10.0]), np.array([0.0])
    >>> def mode(key):
    ...     b = on if key[0] else off
    ...     return Mode(key, lambda t, x, b=b: A @ x + b, lambda t, x: A, affine=(A, b))
    >>> sw = HybridSystem(n_states=1, n_dynamic=1, controlled=[True], mode=mode)
    >>> avg = averaged_system(sw, [((True,), 0.3), ((False,), 0.7)], 1e-3)
    >>> avg.mode(()).affine[1].tolist()
    [3.0]
    """
    layout = AveragedLayout(system.controlled, phases, period)
    patterns: dict = {}
    modes: dict = {}

    def pattern(key):
        key = tuple(bool(v) for v in key)
        hit = patterns.get(key)
        if hit is None:
            hit = patterns[key] = AveragedPattern(layout, system, key, coenergy)
        return hit

    def mode(key):
        key = tuple(bool(v) for v in key)
        hit = modes.get(key)
        if hit is None:
            hit = modes[key] = pattern(key).mode()
        return hit

    names = system.switch_names
    avg = HybridSystem(n_states=system.n_states + 1, n_dynamic=system.n_dynamic,
                       controlled=[False] * layout.n_switches, mode=mode,
                       switch_names=layout.names(names) if names else None,
                       n_signals=system.n_signals)
    avg.layout = layout
    avg.pattern = pattern
    return avg

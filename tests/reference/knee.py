"""Independent reference equations for the Tucker & Fite (2010) knee.

Everything here is written in plain numpy / scipy / sympy from the paper
(see ``/work/shared/paper/EQUATIONS.md``) and from first principles.  Nothing
is imported from ``bondgraph``: these functions are the yardstick the
compiler's derived equations are measured against.

Sign convention
---------------
* ``theta_k`` is the knee angle measured from full extension and
  ``omega = dtheta_k/dt``.
* ``alpha = alpha_o - theta_k`` is the angle between the links L1 and L2,
  and the effective ball-screw length is
  ``x(theta_k) = sqrt(L1^2 + L2^2 - 2 L1 L2 cos(alpha))`` (eqs. 1-2).
* ``k_theta`` is the positive magnitude of eq. 5,
  ``k_theta = x / (L1 L2 sin(alpha)) = |dtheta_k/dx|`` (valid for
  ``0 < alpha < pi``, which covers the knee's range 0..1.5 rad).
* The kinematic chain is ``omega = k_theta * xdot`` and
  ``xdot = kl * omega_m``: ``xdot`` is the ball-nut speed and ``omega_m`` the
  motor speed, with their positive directions chosen so that both are
  positive when ``omega`` is positive.  (Geometrically ``dx/dtheta_k < 0``:
  the screw shortens as the knee flexes, so ``xdot = -d x/dt``.)
* Motor torque is ``kt * i``, back-EMF is ``kt * omega_m``; a positive
  terminal voltage ``V`` drives a current ``i`` that gives positive knee
  torque.

With this convention the paper's reduced model (Fig. 4) reads

* eq. 9:  ``Lm di/dt = V - Rm i - keq omega``
* eq. 10: ``Jeq domega/dt = tau_ext - beq omega + keq i``

with ``Jeq``, ``beq``, ``keq`` of eqs. 6-8.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import scipy.linalg
import sympy as sp

#: Table I of the paper (SI units).
TABLE_I = {
    "L1": 0.303,       # m
    "L2": 0.064,       # m
    "alpha_o": 2.21,   # rad
    "kt": 6.03e-2,     # N m / A
    "kl": 3.2e-4,      # m / rad
    "Lm": 3.29e-4,     # H
    "Rm": 1.6,         # ohm
    "Jm": 1.46e-5,     # kg m^2
    "ml": 1.04,        # kg
    "Jk": 0.15,        # kg m^2
    "bm": 6.2e-5,      # N m s / rad
    "bl": 0.0,         # kg / s
    "bk": 0.0,         # N m s / rad
}


# ---------------------------------------------------------------------------
# numeric kinematics
# ---------------------------------------------------------------------------

def screw_length_numeric(theta, L1, L2, alpha_o):
    """Effective ball-screw length x(theta_k) of eqs. 1-2.

    Parameters
    ----------
    theta : float or array_like
        Knee angle from full extension, rad.
    L1, L2 : float
        Link lengths, m.
    alpha_o : float
        Link angle at full extension, rad.

    Returns
    -------
    ndarray
        ``sqrt(L1^2 + L2^2 - 2 L1 L2 cos(alpha_o - theta))``, m.
    """
    alpha = alpha_o - np.asarray(theta, dtype=float)
    return np.sqrt(L1**2 + L2**2 - 2.0 * L1 * L2 * np.cos(alpha))


def k_theta_numeric(theta, L1, L2, alpha_o):
    """Linkage Jacobian magnitude k_theta = |dtheta_k/dx| of eq. 5.

    Parameters
    ----------
    theta : float or array_like
        Knee angle from full extension, rad.
    L1, L2, alpha_o : float
        Linkage geometry (Table I).

    Returns
    -------
    ndarray
        ``x / (L1 L2 sin(alpha))`` with ``alpha = alpha_o - theta``, rad/m.
        Positive for ``0 < alpha < pi``.
    """
    alpha = alpha_o - np.asarray(theta, dtype=float)
    x = screw_length_numeric(theta, L1, L2, alpha_o)
    return x / (L1 * L2 * np.sin(alpha))


def k_theta_fd(theta, L1, L2, alpha_o, h=1e-6):
    """k_theta by central-difference differentiation of the geometry x(theta).

    Independent of eq. 5: only eqs. 1-2 are used, and
    ``k_theta = 1 / |dx/dtheta_k|``.

    Parameters
    ----------
    theta : float or array_like
        Knee angle, rad.
    L1, L2, alpha_o : float
        Linkage geometry.
    h : float, optional
        Step of the central difference, rad.

    Returns
    -------
    ndarray
        Finite-difference estimate of k_theta, rad/m.
    """
    theta = np.asarray(theta, dtype=float)
    xp = screw_length_numeric(theta + h, L1, L2, alpha_o)
    xm = screw_length_numeric(theta - h, L1, L2, alpha_o)
    return 1.0 / np.abs((xp - xm) / (2.0 * h))


def reduced_parameters_numeric(theta, p=None):
    """Reduced knee parameters of eqs. 5-8 and 14, in plain numpy.

    Parameters
    ----------
    theta : float or array_like
        Knee angle, rad.
    p : dict, optional
        Parameters with the keys of :data:`TABLE_I` (default: Table I).

    Returns
    -------
    dict
        ``k_theta`` (rad/m), ``Jeq`` (kg m^2), ``beq`` (N m s/rad),
        ``keq`` (N m/A) and ``btot = beq + keq^2/Rm`` (N m s/rad).
    """
    p = TABLE_I if p is None else p
    kth = k_theta_numeric(theta, p["L1"], p["L2"], p["alpha_o"])
    Jeq = p["Jk"] + (p["ml"] + p["Jm"] / p["kl"] ** 2) / kth**2
    beq = p["bk"] + (p["bl"] + p["bm"] / p["kl"] ** 2) / kth**2
    keq = p["kt"] / (p["kl"] * kth)
    btot = beq + keq**2 / p["Rm"]
    return {"k_theta": kth, "Jeq": Jeq, "beq": beq, "keq": keq, "btot": btot}


# ---------------------------------------------------------------------------
# sympy: symbols and the paper's expressions
# ---------------------------------------------------------------------------

_POSITIVE = ("L1", "L2", "alpha_o", "kt", "kl", "Lm", "Rm", "Jm", "ml", "Jk")
_NONNEGATIVE = ("bm", "bl", "bk")
_REAL = ("theta_k", "omega", "i", "V", "tau_ext")


def paper_symbols():
    """Sympy symbols of the paper.

    Assumptions
    -----------
    * ``L1 L2 alpha_o kt kl Lm Rm Jm ml Jk``: ``positive=True``
      (lengths, constants, inductance, resistance, inertias, mass).
    * ``bm bl bk``: ``nonnegative=True`` (hence real); Table I has
      ``bl = bk = 0``.
    * ``theta_k omega i V tau_ext``: ``real=True`` (states and inputs of
      either sign).

    No assumption is placed on ``sin(alpha_o - theta_k)``; the expressions of
    eq. 5 are the magnitude only where ``0 < alpha < pi``.  Symbols with the
    same name and assumptions are cached by sympy, so repeated calls return
    identical symbols.

    Returns
    -------
    types.SimpleNamespace
        Attributes named exactly as above; ``vars(ns)`` gives a dict.
    """
    ns = {n: sp.Symbol(n, positive=True) for n in _POSITIVE}
    ns.update({n: sp.Symbol(n, nonnegative=True) for n in _NONNEGATIVE})
    ns.update({n: sp.Symbol(n, real=True) for n in _REAL})
    return SimpleNamespace(**ns)


def _ns(s):
    return paper_symbols() if s is None else s


def paper_k_theta(s=None):
    """Eq. 5: ``sqrt(L1^2+L2^2-2 L1 L2 cos(alpha)) / (L1 L2 sin(alpha))``.

    ``alpha = alpha_o - theta_k`` (eq. 2).
    """
    s = _ns(s)
    alpha = s.alpha_o - s.theta_k
    x = sp.sqrt(s.L1**2 + s.L2**2 - 2 * s.L1 * s.L2 * sp.cos(alpha))
    return x / (s.L1 * s.L2 * sp.sin(alpha))


def paper_Jeq(s=None):
    """Eq. 6: ``Jeq = Jk + (1/k_theta)^2 (ml + Jm/kl^2)`` as f(theta_k)."""
    s = _ns(s)
    return s.Jk + (s.ml + s.Jm / s.kl**2) / paper_k_theta(s) ** 2


def paper_beq(s=None):
    """Eq. 7: ``beq = bk + (1/k_theta)^2 (bl + bm/kl^2)`` as f(theta_k)."""
    s = _ns(s)
    return s.bk + (s.bl + s.bm / s.kl**2) / paper_k_theta(s) ** 2


def paper_keq(s=None):
    """Eq. 8: ``keq = kt / (kl k_theta)`` as f(theta_k)."""
    s = _ns(s)
    return s.kt / (s.kl * paper_k_theta(s))


def paper_btot(s=None):
    """Eq. 14: ``btot = beq + keq^2 / Rm``."""
    s = _ns(s)
    return paper_beq(s) + paper_keq(s) ** 2 / s.Rm


def paper_eq9_didt(s=None):
    """Eq. 9: ``di/dt = (V - Rm i - keq omega) / Lm``."""
    s = _ns(s)
    return (s.V - s.Rm * s.i - paper_keq(s) * s.omega) / s.Lm


def paper_eq10_domegadt(s=None):
    """Eq. 10: ``domega/dt = (tau_ext - beq omega + keq i) / Jeq(theta_k)``."""
    s = _ns(s)
    num = s.tau_ext - paper_beq(s) * s.omega + paper_keq(s) * s.i
    return num / paper_Jeq(s)


def paper_eq11_domegadt(s=None):
    """Eq. 11 (leads open, i = 0): ``(tau_ext - beq omega) / Jeq``."""
    s = _ns(s)
    return (s.tau_ext - paper_beq(s) * s.omega) / paper_Jeq(s)


def paper_eq12_current(s=None):
    """Eq. 12 (leads shorted, steady state): ``i = -(keq/Rm) omega``."""
    s = _ns(s)
    return -paper_keq(s) / s.Rm * s.omega


def paper_eq13_domegadt(s=None):
    """Eq. 13 (leads shorted): ``(tau_ext - btot omega) / Jeq``."""
    s = _ns(s)
    return (s.tau_ext - paper_btot(s) * s.omega) / paper_Jeq(s)


# ---------------------------------------------------------------------------
# sympy: independent Lagrange derivation of the full Fig. 2 model
# ---------------------------------------------------------------------------

def _lagrange_equation(L, D, Q, qj, t):
    """``d/dt dL/dqdot - dL/dq + dD/dqdot - Q`` for one coordinate."""
    qd = sp.diff(qj, t)
    return sp.diff(sp.diff(L, qd), t) - sp.diff(L, qj) + sp.diff(D, qd) - Q


def lagrange_full_knee(s=None):
    """Exact equations of motion of the full Fig. 2 model by Lagrange.

    Generalized coordinates: the knee angle ``theta_k`` and the coil charge
    ``q`` (``i = dq/dt``).  The ball-nut displacement is ``-x(theta_k)`` with
    ``x`` from eqs. 1-2, differentiated by sympy; the motor angle is the
    ball-nut displacement over ``kl``.  Hence ``xdot = s'(theta_k) omega``
    and ``omega_m = xdot / kl`` with ``s' = -dx/dtheta_k``.

    * kinetic energy ``T = Jk omega^2/2 + ml xdot^2/2 + Jm omega_m^2/2``
    * magnetic co-energy ``Lm i^2 / 2``
    * Rayleigh function
      ``D = Rm i^2/2 + bm omega_m^2/2 + bl xdot^2/2 + bk omega^2/2``
    * generalized forces from virtual work
      ``dW = (V - kt omega_m) dq + (tau_ext + kt i dphi_m/dtheta_k) dtheta_k``
      (gyrator: motor torque ``kt i`` on the motor angle, back-EMF
      ``kt omega_m`` against ``V``).

    Parameters
    ----------
    s : SimpleNamespace, optional
        Symbols from :func:`paper_symbols`.

    Returns
    -------
    (sympy.Expr, sympy.Expr)
        ``(di/dt, domega/dt)`` in ``theta_k, omega, i, V, tau_ext`` and the
        parameters.
    """
    s = _ns(s)
    t = sp.Symbol("t", real=True)
    th = sp.Function("theta")(t)
    q = sp.Function("q")(t)
    thd, qd = sp.diff(th, t), sp.diff(q, t)

    x = sp.sqrt(s.L1**2 + s.L2**2 - 2 * s.L1 * s.L2 * sp.cos(s.alpha_o - th))
    ds_dth = -sp.diff(x, th)            # ball-nut travel per knee radian
    xdot = ds_dth * thd
    om_m = xdot / s.kl
    dphim_dth = ds_dth / s.kl           # motor angle per knee radian

    T = (s.Jk * thd**2 + s.ml * xdot**2 + s.Jm * om_m**2) / 2
    Lag = T + s.Lm * qd**2 / 2
    D = (s.Rm * qd**2 + s.bm * om_m**2 + s.bl * xdot**2 + s.bk * thd**2) / 2
    Q_th = s.tau_ext + s.kt * qd * dphim_dth
    Q_q = s.V - s.kt * om_m

    e_th = _lagrange_equation(Lag, D, Q_th, th, t)
    e_q = _lagrange_equation(Lag, D, Q_q, q, t)

    a_th, a_q = sp.Symbol("a_theta"), sp.Symbol("a_q")
    subs_hi = {sp.diff(th, t, 2): a_th, sp.diff(q, t, 2): a_q}
    subs_lo = {thd: s.omega, qd: s.i}
    eqs = [e.subs(subs_hi).subs(subs_lo).subs(th, s.theta_k)
           for e in (e_th, e_q)]
    M, rhs = sp.linear_eq_to_matrix(eqs, [a_th, a_q])   # M a = rhs
    a = M.LUsolve(rhs)
    return a[1], a[0]


# ---------------------------------------------------------------------------
# numeric helpers: affine ODE solution and efficiency
# ---------------------------------------------------------------------------

def affine_solution(A, b, x0, t):
    """Exact solution of ``dx/dt = A x + b`` (constant ``b``).

    Uses ``expm`` of the augmented matrix ``[[A, b], [0, 0]]``, so singular
    ``A`` (e.g. a double integrator) is handled.

    Parameters
    ----------
    A : array_like, shape (n, n) (or scalar for n = 1)
    b : array_like, shape (n,)
    x0 : array_like, shape (n,)
    t : float or array_like, shape (m,)

    Returns
    -------
    ndarray
        Shape ``(n,)`` for scalar ``t``, ``(m, n)`` for array ``t``.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    b = np.asarray(b, dtype=float).reshape(n)
    z0 = np.append(np.asarray(x0, dtype=float).reshape(n), 1.0)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, b
    ts = np.asarray(t, dtype=float)
    out = np.array([(scipy.linalg.expm(M * tk) @ z0)[:n]
                    for tk in np.atleast_1d(ts)])
    return out[0] if ts.ndim == 0 else out


def efficiency_eq18(V, w, keq, Rm, beq):
    """Eq. 18: ``eta = (keq w V - V^2) / ((Rm beq + keq^2) w^2 - keq w V)``.

    Generated electrical power over absorbed mechanical power at constant
    current and speed ``w`` (sign convention of the module: generated power
    positive).
    """
    V, w = np.asarray(V, dtype=float), np.asarray(w, dtype=float)
    return (keq * w * V - V**2) / ((Rm * beq + keq**2) * w**2 - keq * w * V)


def efficiency_eq20(gamma, keq, Rm, beq):
    """Eq. 20: ``eta = gamma (1 - gamma) keq^2 / (Rm beq + gamma keq^2)``."""
    g = np.asarray(gamma, dtype=float)
    return g * (1.0 - g) * keq**2 / (Rm * beq + g * keq**2)


def efficiency_eq20_optimum(keq, Rm, beq):
    """Closed-form maximiser of eq. 20.

    With ``r = Rm beq / keq^2``, ``d eta/d gamma = 0`` gives
    ``gamma^2 + 2 r gamma - r = 0``, i.e. ``gamma* = sqrt(r^2 + r) - r``.

    Returns
    -------
    (float, float)
        ``(gamma*, eta(gamma*))``.
    """
    r = Rm * beq / keq**2
    g = np.sqrt(r * r + r) - r
    return g, efficiency_eq20(g, keq, Rm, beq)


def max_damping_angle(p=None, lo=0.5, hi=1.2):
    """The knee angle where ``btot`` peaks: bisection on a centred difference of the numpy
    ``btot`` of :func:`reduced_parameters_numeric` (no sympy, no optimiser)."""
    def slope(th):
        return (reduced_parameters_numeric(th + 1e-6, p)["btot"]
                - reduced_parameters_numeric(th - 1e-6, p)["btot"]) / 2e-6
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if slope(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def eq20_peak(r):
    """``(eta*, gamma*)`` of eq. 20 with ``r = Rm beq / keq^2``, by hand:
    d eta/d gamma = 0 gives ``r - 2 r g - g^2 = 0``, ``g* = sqrt(r (1 + r)) - r``."""
    g = np.sqrt(r * (1.0 + r)) - r
    return g * (1.0 - g) / (r + g), g

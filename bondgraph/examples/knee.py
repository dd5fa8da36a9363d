"""The knee of Tucker & Fite (2010) in the Python DSL: Fig. 2 and Fig. 4.

They say exactly what ``models/knee_full.yaml`` and ``models/knee_reduced.yaml``
say; the tests check that both give identical equations.

Examples
--------
>>> spec = knee_reduced()
>>> [e.name for e in spec.elements][:3]
['V', 'coil', 'Rm']
"""
from __future__ import annotations

from ..model import Model, ModelSpec

__all__ = ["TABLE_I", "knee_full", "knee_reduced"]

#: Table I of the paper (SI units).
TABLE_I = dict(L1=0.303, L2=0.064, alpha_o=2.21, kt=6.03e-2, kl=3.2e-4, Lm=3.29e-4, Rm=1.6,
               Jm=1.46e-5, ml=1.04, Jk=0.15, bm=6.2e-5, bl=0.0, bk=0.0)

K_THETA = "sqrt(L1^2 + L2^2 - 2*L1*L2*cos({a})) / (L1*L2*sin({a}))"


def _motor(m: Model) -> None:
    m.Se("V", value="V")
    m.junction1("coil")
    m.R("Rm", value="Rm")
    m.I("Lm", value="Lm", initial="Lm*i0")
    m.bonds("V -> coil", "coil -> Rm", "coil -> Lm")


def knee_full() -> ModelSpec:
    """Fig. 2: motor, ball screw, linkage MTF with k_theta(theta_k), knee. The knee's
    inertia is the preferred state: p_Lm, p_Jk, theta_k."""
    m = Model("knee_full")
    m.parameters(**TABLE_I, V=0.0, tau_ext=10.0, theta0=0.3, i0=0.0, omega0=0.0)
    m.signal("theta_k", integral_of="knee", initial="theta0")
    _motor(m)
    m.GY("kt", "kt")
    m.junction1("rotor")
    m.I("Jm", value="Jm")
    m.R("bm", value="bm")
    m.TF("kl", "kl")
    m.junction1("nut")
    m.I("ml", value="ml")
    m.R("bl", value="bl")
    m.MTF("k_theta", K_THETA.format(a="alpha_o - theta_k"))
    m.junction1("knee")
    m.I("Jk", value="Jk", initial="Jk*omega0", state=True)   # the knee carries the state
    m.R("bk", value="bk")
    m.Se("tau_ext", value="tau_ext")
    m.bonds("coil -> kt", "kt -> rotor", "rotor -> Jm", "rotor -> bm", "rotor -> kl",
            "kl -> nut", "nut -> ml", "nut -> bl", "nut -> k_theta", "k_theta -> knee",
            "knee -> Jk", "knee -> bk", "tau_ext -> knee")
    return m.spec()


def knee_reduced() -> ModelSpec:
    """Fig. 4 at a fixed knee angle, with Jeq, beq, keq from eqs. 5-8."""
    m = Model("knee_reduced")
    m.parameters(**TABLE_I, theta_k=0.75)
    m.parameters(alpha="alpha_o - theta_k", k_theta=K_THETA.format(a="alpha"),
                 Jeq="Jk + (1/k_theta)^2 * (ml + (1/kl)^2 * Jm)",
                 beq="bk + (1/k_theta)^2 * (bl + (1/kl)^2 * bm)",
                 keq="kt / (kl*k_theta)")
    m.parameters(V=0.0, tau_ext=10.0, i0=0.0, omega0=0.0)
    _motor(m)
    m.GY("keq", "keq")
    m.junction1("knee")
    m.I("Jeq", value="Jeq", initial="Jeq*omega0")
    m.R("beq", value="beq")
    m.Se("tau_ext", value="tau_ext")
    m.bonds("coil -> keq", "keq -> knee", "knee -> Jeq", "knee -> beq", "tau_ext -> knee")
    return m.spec()

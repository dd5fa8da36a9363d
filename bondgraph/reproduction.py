"""Tucker & Fite (2010) rebuilt from the model files: the data of Figs. 5 and 7-9 and the
reproduction report (docs/reproduction.md, written by ``scripts/make_report.py``).

Every number comes from the models in ``models/`` through the public API: the regeneration
analysis (:mod:`bondgraph.regen`) for Figs. 5 and 8, periodic steady states of
``pwm_braking.yaml`` for Fig. 7 and its runs' exact window means for Fig. 9. The operating
points the paper does not give (knee speed, capacitor voltage) are chosen here, stated in the
report, and can be changed.

Examples
--------
>>> rows = {r["quantity"]: r for r in paper_constants()}
>>> round(rows["electrical time constant Lm/Rm"]["model"] * 1e3, 4)   # ms, Table I
0.2056
"""
from __future__ import annotations

import os

import numpy as np

from .analysis import realised_gamma, run_damping
from .compiler import compile_model
from .regen import regen_numbers
from .simulation import simulate
from .steady import periodic_steady_state
from .yamlio import load

__all__ = ["MODELS", "PAPER", "FIG7", "FIG9", "FIG9_VOLTAGES", "FREQUENCIES", "DUTIES",
           "manifold",
           "fig7_damping", "fig9_efficiency", "paper_constants", "simulated_rows", "render",
           "report"]

MODELS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models")

#: What the paper quotes (EQUATIONS.md).
PAPER = {"tau_e": 0.3e-3, "fig5_torque_axis": 600.0, "fig7_max": 3e4, "fig8_eta": 0.76,
         "fig8_gamma": 0.12, "fig9_eta": 0.18}

#: Fig. 7's operating point (not in the paper): the knee at the angle of maximum damping,
#: the capacitor above the back-EMF, so that the leads are open when the MOSFETs are off.
FIG7 = {"theta_k": 0.852, "omega_k": 2.0, "V_uc0": 30.0}
#: Fig. 9's (not in the paper): the model file's own knee speed and capacitor voltage, and
#: capacitor voltages from a quarter to 1.25 times the back-EMF (48 V at 4 rad/s).
FIG9 = {"theta_k": 0.852, "omega_k": 4.0, "V_uc0": 12.0, "f_pwm": 6400.0}
FIG9_VOLTAGES = (12.0, 24.0, 36.0, 48.0, 60.0)
FREQUENCIES = 100.0 * 2.0 ** np.arange(9)          # 100 Hz to 25.6 kHz, in octaves
DUTIES = np.round(np.linspace(0.0, 1.0, 21), 12)   # 0 to 100 % in 5 % steps
T_END, WINDOW = 0.04, (0.02, 0.04)                 # two periods at 100 Hz, 1024 at 25.6 kHz


def _values(name, overrides=None):
    spec = load(os.path.join(MODELS, name))
    if overrides:
        spec = spec.with_parameters(overrides)
    return spec, compile_model(spec).values()


def manifold(angles=np.linspace(0.0, 1.5, 31), speeds=np.linspace(0.0, 6.0, 13),
             overrides=None) -> dict:
    """Figs. 5 and 8: ``bg regen`` of ``knee_reduced.yaml`` over knee angle and speed."""
    spec, values = _values("knee_reduced.yaml", overrides)
    return regen_numbers(spec, values, angles, speeds, angle="theta_k")


def _pwm(point, f, d, overrides):
    spec = load(os.path.join(MODELS, "pwm_braking.yaml"))
    res = simulate(spec, t_end=T_END, window=WINDOW,
                   overrides={**point, **(overrides or {}), "f_pwm": float(f), "duty": float(d)})
    if not res.success:
        raise RuntimeError(f"pwm_braking at {f:g} Hz, duty {d:g}: {res.message}")
    return res


def _steady(point, f, d, overrides):
    spec = load(os.path.join(MODELS, "pwm_braking.yaml"))
    over = {**point, **(overrides or {}), "f_pwm": float(f), "duty": float(d)}
    return periodic_steady_state(spec, overrides=over, hold=["Cuc"]).result


def fig7_damping(frequencies=FREQUENCIES, duties=DUTIES, point=FIG7, overrides=None,
                 method="steady") -> dict:
    """Fig. 7: the damping at the ball nut (kg/s) over switching frequency and duty.

    Each point is the mean braking force at the nut over the mean nut speed,
    ``k_theta**2 * mean(tau) / omega``, from exact means of ``pwm_braking.yaml``:

    - ``method="steady"`` (default): over one period of the periodic steady state with
      the capacitor held at ``V_uc0`` (:func:`bondgraph.steady.periodic_steady_state`);
    - ``method="run"``: over the window ``WINDOW`` of a run from rest to ``T_END``, the
      capacitor charging meanwhile (what a measurement, or ngspice, sees).

    Returns the grid with the ideal bounds at the nut: leads open (``beq``) and shorted
    (``beq + keq**2/Rm``, without the MOSFETs' resistance).
    """
    if method not in ("steady", "run"):
        raise ValueError(f"method must be 'steady' or 'run', not {method!r}")
    spec, values = _values("pwm_braking.yaml", {**point, **(overrides or {})})
    k2 = values["k_theta"] ** 2
    if method == "steady":
        def damping(f, d):
            return run_damping(_steady(point, f, d, overrides), "omega_k",
                               ratio=values["k_theta"])
    else:
        def damping(f, d):
            return run_damping(_pwm(point, f, d, overrides), "omega_k", WINDOW,
                               ratio=values["k_theta"])
    grid = np.array([[damping(f, d) for d in duties] for f in frequencies])
    return {"frequencies": np.asarray(frequencies, float).tolist(),
            "duties": np.asarray(duties, float).tolist(), "damping": grid.tolist(),
            "b_open": k2 * values["beq"],
            "b_short": k2 * (values["beq"] + values["keq"] ** 2 / values["Rm"]),
            "point": dict(point), "method": method,
            "window": list(WINDOW) if method == "run" else None}


def fig9_efficiency(duties=DUTIES, point=FIG9, overrides=None) -> dict:
    """Fig. 9: regeneration efficiency of PWM braking (energy into the capacitor over the
    mechanical energy in) against the normalised damping it realises, and where the rest
    of the energy goes (the window ledger, grouped)."""
    spec, values = _values("pwm_braking.yaml", {**point, **(overrides or {})})
    b_open = values["beq"]
    b_short = values["beq"] + values["keq"] ** 2 / values["Rm"]
    rows = []
    for d in duties:
        res = _pwm(point, point["f_pwm"], d, overrides)
        b = run_damping(res, "omega_k", WINDOW)
        led = res.ledger_over(WINDOW)
        e_in = led.supplied["omega_k"]
        groups = {"capacitor": led.stored.get("Cuc", 0.0),
                  "coil": led.dissipated.get("Rm", 0.0),
                  "mosfets": sum(v for k, v in led.dissipated.items() if k.startswith("Ron")),
                  "diodes": sum(v for k, v in led.dissipated.items() if k.startswith("Rd")),
                  "friction": led.dissipated.get("beq", 0.0),
                  "leakage": sum(v for k, v in led.dissipated.items()
                                 if k.startswith("leak")),
                  "inductor (change)": led.stored.get("Lm", 0.0)}
        rows.append({"duty": float(d), "damping": b,
                     "gamma": realised_gamma(b, b_open, b_short),
                     "efficiency": groups["capacitor"] / e_in, "energy_in": e_in,
                     "shares": {k: v / e_in for k, v in groups.items()}})
    return {"rows": rows, "b_open": b_open, "b_short": b_short, "point": dict(point),
            "window": list(WINDOW)}


def _reproducing_rm(values):
    """The coil resistance that would give the paper's tau_e, and the one that would give
    Fig. 8's peak: eta* = (sqrt(1 + r) - sqrt(r))**2 with r = Rm beq/keq**2, so
    r = (1 - eta*)**2 / (4 eta*) (eq. 20's peak, solved by hand)."""
    r = (1.0 - PAPER["fig8_eta"]) ** 2 / (4.0 * PAPER["fig8_eta"])
    return {"tau_e": values["Lm"] / PAPER["tau_e"],
            "fig8": r * values["keq"] ** 2 / values["beq"]}


def paper_constants(overrides=None) -> list[dict]:
    """Rows of the report that need no simulation: the time constant, Figs. 5 and 8."""
    spec, values = _values("knee_reduced.yaml", overrides)
    m = manifold(overrides=overrides)
    rm = _reproducing_rm(values)
    eta = m["efficiency"]["peak"]
    b_now = values["beq"] + values["keq"] ** 2 / values["Rm"]
    b_then = values["beq"] + values["keq"] ** 2 / rm["fig8"]
    return [
        {"quantity": "electrical time constant Lm/Rm", "unit": "s", "paper": PAPER["tau_e"],
         "model": values["Lm"] / values["Rm"],
         "note": f"Rm = {rm['tau_e']:.3g} ohm would give it (Table I: {values['Rm']:g})"},
        {"quantity": "Fig. 5 torque at 6 rad/s, shorted, maximum", "unit": "N m",
         "paper": PAPER["fig5_torque_axis"], "model": m["torque_range"][1],
         "note": "the paper gives the axis limit, not a value"},
        {"quantity": "Fig. 5 angle of maximum damping", "unit": "rad", "paper": None,
         "model": m["max_damping"]["angle"],
         "note": "the paper: near the middle of the range of motion (0 to about 1.5 rad)"},
        {"quantity": "Fig. 8 peak efficiency eta*", "unit": "", "paper": PAPER["fig8_eta"],
         "model": eta["eta"], "note": f"Rm = {rm['fig8']:.3g} ohm would give it; that Rm "
         f"also raises b_short at theta_k = {values['theta_k']:g} from {b_now:.4g} to "
         f"{b_then:.4g} N m s/rad and tau_e to {1e3 * values['Lm'] / rm['fig8']:.3g} ms"},
        {"quantity": "Fig. 8 gamma at the peak", "unit": "", "paper": PAPER["fig8_gamma"],
         "model": eta["gamma"], "note": "the same Rm gives 0.12 too"},
    ]


def _linearity(duties, b):
    """Largest distance of ``b(duty)`` from the chord between duty 0 and 1, over its range."""
    d, b = np.asarray(duties), np.asarray(b)
    chord = b[0] + (b[-1] - b[0]) * (d - d[0]) / (d[-1] - d[0])
    return float(np.max(np.abs(b - chord)) / abs(b[-1] - b[0]))


def simulated_rows(fig7, fig9, overrides=None) -> list[dict]:
    """Rows of the report from the simulations: Fig. 7's range and shape, Fig. 9's peak
    (``fig9``: one :func:`fig9_efficiency` result per capacitor voltage, the model file's
    first)."""
    _, values = _values("pwm_braking.yaml", {**fig7["point"], **(overrides or {})})
    k2 = values["k_theta"] ** 2
    rm = values["keq"] ** 2 / (PAPER["fig7_max"] / k2 - values["beq"])
    grid = np.asarray(fig7["damping"])
    f = fig7["frequencies"]
    peaks = [(max(f9["rows"], key=lambda r: r["efficiency"]), f9["point"]) for f9 in fig9]
    (best, at), (top, top_at) = peaks[0], max(peaks, key=lambda p: p[0]["efficiency"])
    return [
        {"quantity": "Fig. 7 damping at the ball nut, duty 0 to 1", "unit": "kg/s",
         "paper": PAPER["fig7_max"], "model": float(grid.max()),
         "note": f"from {grid.min():.4g} (leads open) to {grid.max():.4g} (MOSFETs on; the "
         f"ideal short is {fig7['b_short']:.4g}); Rm = {rm:.3g} ohm would give 3e4"},
        {"quantity": f"Fig. 7 distance from linear in duty at {f[0]:g} Hz", "unit": "",
         "paper": None, "model": _linearity(fig7["duties"], grid[0]),
         "note": "the paper: linear in duty at low frequency"},
        {"quantity": f"Fig. 7 distance from linear in duty at {f[-1]:g} Hz", "unit": "",
         "paper": None, "model": _linearity(fig7["duties"], grid[-1]),
         "note": "the paper: nonlinear at high frequency (the coil's time constant)"},
        {"quantity": f"Fig. 9 peak efficiency at {at['f_pwm']:g} Hz, capacitor at "
         f"{at['V_uc0']:g} V", "unit": "", "paper": PAPER["fig9_eta"],
         "model": best["efficiency"],
         "note": f"at duty {best['duty']:g}, gamma {best['gamma']:.3f}, the knee at "
         f"{at['omega_k']:g} rad/s; neither the speed nor the capacitor voltage is in the "
         "paper, and the peak depends on both"},
        {"quantity": f"Fig. 9 peak efficiency, capacitor at {fig9[0]['point']['V_uc0']:g} to "
         f"{fig9[-1]['point']['V_uc0']:g} V", "unit": "", "paper": PAPER["fig9_eta"],
         "model": top["efficiency"],
         "note": f"at {top_at['V_uc0']:g} V, duty {top['duty']:g}, gamma {top['gamma']:.3f}"},
    ]


def _fmt(v, unit):
    if v is None:
        return "-"
    if unit == "s":
        return f"{1e3 * v:.4g} ms"
    return f"{v:.4g}" + (f" {unit}" if unit else "")


def render(rows) -> str:
    """The report's markdown table (``paper``, ``model``, difference and note per row)."""
    out = ["| quantity | paper | model (Table I) | difference | note |",
           "|---|---|---|---|---|"]
    for r in rows:
        diff = "-" if r["paper"] is None else f"{100 * (r['model'] / r['paper'] - 1):+.1f} %"
        out.append(f"| {r['quantity']} | {_fmt(r['paper'], r['unit'])} | "
                   f"{_fmt(r['model'], r['unit'])} | {diff} | {r['note']} |")
    return "\n".join(out) + "\n"


REPORT = """# Reproducing Tucker & Fite (2010)

Generated by `python scripts/make_report.py` from `bondgraph/reproduction.py`; do not edit by
hand (a test regenerates it and compares). One row for every number the paper quotes: the
paper's value, the value the model files give with Table I, and the difference. The figures
are rebuilt in `notebooks/`.

Operating points the paper does not give, chosen here (`bondgraph.reproduction.FIG7`, `FIG9`):
Fig. 7 at theta_k = {f7[theta_k]:g} rad, {f7[omega_k]:g} rad/s, the capacitor at {f7[V_uc0]:g} V
(above the {emf7:.3g} V back-EMF, so the leads are open while the MOSFETs are off); Fig. 9 at
{f9[omega_k]:g} rad/s ({emf9:.3g} V back-EMF), the capacitor at {f9[V_uc0]:g} V (the model file's)
and at {v_lo:g} to {v_hi:g} V. Fig. 7's points are periodic steady states with the capacitor
held at its voltage (exact means over one period, `bondgraph.steady`); Fig. 9's are window means
over [{w0:g}, {w1:g}] s of runs from rest.

## What does not reproduce, and why

Table I's coil resistance `Rm = {rm:g} ohm` does not reproduce three of the quoted numbers, and a
lower one near 1.1 ohm would bring all three close: the electrical time constant ({tau:g} ms needs
{rm_tau:.3g} ohm), the peak of Fig. 8 ({eta8:g} at gamma = {g8:g} needs {rm_fig8:.3g} ohm: eq. 20's
peak depends only on `r = Rm beq/keq^2 = Rm bm/kt^2`, `eta* = (sqrt(1 + r) - sqrt(r))^2`, and
{eta8:g} needs `r = {r8:.4f}`, which puts the peak at gamma = {g8_r:.3f}) and the top of Fig. 7
(about {f7max:.0e} kg/s at the nut needs {rm_fig7:.3g} ohm with ideal switches, {rm_fig7_on:.3g} ohm with
the model's two MOSFETs of {r_on:g} ohm in series, a value the paper does not give). It is not
a clean fit: with `Rm = {rm_fig8:.3g} ohm`, Fig. 5's shorted torque at 6 rad/s would peak at
{fig5_then:.0f} N m, past the paper's {fig5_axis:.0f} N m axis (Table I gives {fig5_now:.0f} N m), and the
motor's share of the shorted-leads damping, `keq^2/Rm`, would be {raise8:.0f} % larger everywhere.
We keep Table I and report the differences: a parameter is never tuned to hit a quoted number.

Fig. 9's measured {eta9:g} is not a property of the knee alone. Averaged over a period, the
half-bridge presents the coil with `(1 - d)(V_uc + 2 V_f)`: PWM braking is eq. 19 at that
voltage (a boost converter). Each run's gamma is where that voltage puts it, and its
efficiency sits a few points below eq. 20 there: the diodes' forward drop, the MOSFETs' and the
diodes' resistance and the ripple's extra `Rm i^2` (notebooks/4_efficiency.ipynb, from the
energy ledger). While the leads are shorted the current still heats the coil and builds its
stored energy, which the next off-interval delivers to the capacitor. What PWM cannot do is
raise the voltage above `V_uc + 2 V_f`: a capacitor far below the back-EMF confines the runs to
high gamma, where eq. 20 itself is low. The simulated peak therefore depends on the capacitor
voltage, which the paper does not give: {peaks}.

"""


def report(fig7=None, fig9=None) -> str:
    """docs/reproduction.md as text (``fig7``/``fig9``: precomputed data, else computed on
    the report's grid: 100 Hz and 25.6 kHz, every 5 % of duty; Fig. 9 at every
    :data:`FIG9_VOLTAGES`)."""
    fig7 = fig7 or fig7_damping(frequencies=[FREQUENCIES[0], FREQUENCIES[-1]])
    fig9 = fig9 or [fig9_efficiency(point={**FIG9, "V_uc0": v}) for v in FIG9_VOLTAGES]
    _, v7 = _values("pwm_braking.yaml", fig7["point"])
    _, v9 = _values("pwm_braking.yaml", fig9[0]["point"])
    _, vr = _values("knee_reduced.yaml")
    rm = _reproducing_rm(vr)
    constants = paper_constants()
    r8 = (1.0 - PAPER["fig8_eta"]) ** 2 / (4.0 * PAPER["fig8_eta"])
    k2 = v7["k_theta"] ** 2
    peaks = ", ".join(
        f"{100 * best['efficiency']:.0f} % at {f9['point']['V_uc0']:g} V"
        for f9 in fig9 for best in [max(f9["rows"], key=lambda r: r["efficiency"])])
    head = REPORT.format(
        f7=fig7["point"], f9=fig9[0]["point"], emf7=v7["keq"] * fig7["point"]["omega_k"],
        emf9=v9["keq"] * fig9[0]["point"]["omega_k"],
        v_lo=fig9[0]["point"]["V_uc0"], v_hi=fig9[-1]["point"]["V_uc0"],
        w0=fig9[0]["window"][0], w1=fig9[0]["window"][1], rm=vr["Rm"], tau=1e3 * PAPER["tau_e"],
        rm_tau=rm["tau_e"], eta8=PAPER["fig8_eta"], g8=PAPER["fig8_gamma"],
        rm_fig8=rm["fig8"], r8=r8, g8_r=np.sqrt(r8) * (np.sqrt(1 + r8) - np.sqrt(r8)),
        f7max=PAPER["fig7_max"],
        rm_fig7=v7["keq"] ** 2 / (PAPER["fig7_max"] / k2 - v7["beq"]),
        rm_fig7_on=v7["keq"] ** 2 / (PAPER["fig7_max"] / k2 - v7["beq"]) - 2 * v7["R_on"],
        r_on=v7["R_on"], fig5_axis=PAPER["fig5_torque_axis"],
        fig5_now=next(r["model"] for r in constants if r["quantity"].startswith("Fig. 5 torque")),
        fig5_then=manifold(overrides={"Rm": rm["fig8"]})["torque_range"][1],
        raise8=100 * (vr["Rm"] / rm["fig8"] - 1), eta9=PAPER["fig9_eta"], peaks=peaks)
    return head + render(constants + simulated_rows(fig7, fig9))

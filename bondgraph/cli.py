"""The ``bg`` command: check, equations, simulate, regen, draw.

Exit status: 0 on success, 2 on bad input (the message names file, line and
element; no traceback), 1 on a failed run or an internal error, 130 on Ctrl-C and
143 on SIGTERM (one line, no traceback; outputs are written atomically, so none is
left half-written, and an existing output survives a failed or interrupted run). The same
program is installed as ``bg`` and as ``bgsim`` (in bash and zsh ``bg`` is a builtin).

Examples
--------
>>> main(["check", "no/such/model.yaml"])
2
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import warnings

import numpy as np

from .errors import BondGraphError, ModelError

__all__ = ["main"]


def _parse_set(items) -> dict[str, float]:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ModelError(f"--set {item!r}: expected NAME=VALUE")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise ModelError(f"--set {item!r}: value '{value}' is not a number") from None
    return out


def _parse_window(text):
    if text is None:
        return None
    a, sep, b = text.partition(":")
    try:
        w = (float(a), float(b))
    except ValueError:
        w = None
    if not sep or w is None or not w[0] < w[1]:
        raise ModelError(f"--window {text!r}: expected T0:T1 with T0 < T1")
    return w


def _parse_mode(items, spec) -> dict[str, bool]:
    names = {w.name for w in spec.switches}
    mode = {}
    for item in items or []:
        name, _, state = item.partition("=")
        if name not in names or state not in ("on", "off"):
            raise ModelError(f"--mode {item!r}: expected SWITCH=on|off with a switch of the "
                             f"model ({', '.join(sorted(names)) or 'none'})")
        mode[name] = state == "on"
    return mode


def _load(path, overrides=None):
    from .yamlio import load
    spec = load(path)
    return spec.with_parameters(overrides) if overrides else spec


def cmd_check(args, out) -> int:
    from .causality import StorageCausality, assign_causality, check_initial
    from .graph import build_graph
    spec = _load(args.model)
    bg = build_graph(spec)
    mode = _parse_mode(args.mode, spec)
    c = assign_causality(bg, mode)
    for name, kind in c.storage.items():
        if kind is StorageCausality.DERIVATIVE:
            check_initial(bg, bg.element(name))
    from .errors import ModelErrors
    from .model import numeric_values
    from .validate import element_value_errors
    bad = element_value_errors(spec, numeric_values(spec))   # the file's own numbers
    if bad:
        raise ModelErrors(bad)
    out.write(f"model '{spec.name}' ({spec.file}): {len(spec.elements)} elements, "
              f"{len(spec.bonds)} bonds: valid\n")
    included = {}
    for p in spec.parameters:
        if p.source is not None and p.source.file not in (spec.file, "<dsl>"):
            included[p.source.file] = included.get(p.source.file, 0) + 1
    for file, k in included.items():
        shown = os.path.relpath(file, os.path.dirname(os.path.realpath(spec.file)))
        out.write(f"included: {shown} ({k} parameter{'s' if k != 1 else ''})\n")
    if spec.switches:
        state = ", ".join(f"{w.name} ({w.kind}) {'on' if mode.get(w.name, True) else 'off'}"
                          for w in spec.switches)
        out.write(f"switches: {state}\n(causality of this mode; every mode reached in a "
                  "simulation is derived on its own; choose one with --mode NAME=on|off)\n")
    out.write("\ncausality (SCAP), bond by bond:\n")
    width = max((len(f"{b.tail} -> {b.head}") for b in spec.bonds), default=10)
    for b in spec.bonds:
        recv = c.effort_to[b.name]
        out.write(f"  {b.name:<5} {f'{b.tail} -> {b.head}':<{width}}  effort into "
                  f"{recv:<10} flow into {b.head if recv == b.tail else b.tail:<10} "
                  f"[{c.reason[b.name]}]\n")
    out.write("\nstorages:\n")
    for name, kind in c.storage.items():
        el = bg.element(name)
        state = f"state {bg.etype(name).state}_{name}" if kind.value == "integral" else \
            "no state: eliminated (dependent storage)"
        out.write(f"  {name:<10} {el.type}  {kind.value:<10} {state}\n")
    states = [f"{bg.etype(n).state}_{n}" for n, k in c.storage.items()
              if k.value == "integral"] + [s.name for s in spec.signals]
    for s in spec.signals:
        out.write(f"  signal {s.name}: integral of the flow at '{s.integral_of}'\n")
    out.write(f"\nstate variables ({len(states)}): {', '.join(states)}\n")
    return 0


def _equations_json(eq, p_values) -> dict:
    return {
        "model": eq.name, "mode": dict(eq.mode),
        "states": [{"name": s.name, "element": s.element, "quantity": s.quantity,
                    "initial": str(s.initial)} for s in eq.states],
        "inputs": [{"name": i.name, "symbol": str(i.symbol), "kind": i.kind,
                    "value": str(i.value)} for i in eq.inputs],
        "parameters": {p.name: {"value": p_values[p.name],
                                "definition": None if p.definition is None
                                else str(p.definition)} for p in eq.parameters},
        "rhs": {s.name: str(r) for s, r in zip(eq.states, eq.rhs)},
        "observed": {k: str(v) for k, v in eq.observed.items()},
        "derivative_storages": list(eq.derivative_storages),
        "algebraic_loops": [list(x) for x in eq.algebraic_loops],
    }


def _paper_json(pf) -> dict | None:
    """The paper form (:mod:`bondgraph.paperform`) as JSON: sympy strings and its text."""
    if pf is None:
        return None
    return {
        "variables": [{"name": str(v), "state": st.name, "element": el.name,
                       "definition": str(x)} for v, st, el, x in pf.variables],
        "inputs": {str(u): name for u, name in pf.inputs.items()},
        "rows": [{"state": r.state, "lhs": [[str(c), str(v)] for c, v in r.lhs],
                  "rhs": [[str(c), str(m)] for c, m in r.rhs]} for r in pf.rows],
        "named": [{"name": n.name, "symbol": str(n.symbol), "args": [str(a) for a in n.args],
                   "definition": str(n.definition), "kind": n.kind, "what": n.what}
                  for n in pf.named],
        "text": pf.text().splitlines(),
    }


def cmd_equations(args, out) -> int:
    import sympy as sp

    from .compiler import compile_model
    from .paperform import paper_form
    overrides = _parse_set(args.set)
    spec = _load(args.model, overrides)
    if args.averaged:
        return _averaged_equations(spec, args, out)
    compiled = compile_model(spec)
    eq = compiled.equations
    pv = compiled.values()
    pf = paper_form(spec)
    if args.format == "json":
        doc = _equations_json(eq, pv)
        doc["paper_form"] = _paper_json(pf)
        out.write(json.dumps(doc, indent=2) + "\n")
        return 0
    latex = args.format == "latex"
    fmt = sp.latex if latex else str
    dot = (lambda n: rf"\dot{{{sp.latex(sp.Symbol(n))}}}") if latex else (lambda n: f"d{n}/dt")
    head = [f"model {eq.name}"]
    if eq.mode:
        head.append("mode: " + ", ".join(f"{k} {'on' if v else 'off'}" for k, v in eq.mode.items()))
    head += [f"states: {', '.join(s.name for s in eq.states)}",
             f"inputs: {', '.join(f'{i.symbol} = {i.value}' for i in eq.inputs)}"]
    if eq.derivative_storages:
        head.append(f"eliminated (derivative causality): {', '.join(eq.derivative_storages)}")
    out.write("".join(f"% {h}\n" if latex else f"{h}\n" for h in head))
    if pf is not None:          # M(theta) dv/dt = F in named quantities
        out.write(pf.text(latex=latex) + "\n")
        return 0
    for s, r in zip(eq.states, eq.rhs):
        out.write(f"{dot(s.name)} = {fmt(r)}\n")
    return 0


def _averaged_equations(spec, args, out) -> int:
    import sympy as sp

    from .averaged import averaged_equations
    if not (math.isfinite(args.t_end) and args.t_end > 0.0):
        raise ModelError(f"--t-end {args.t_end:g}: expected a time > 0")
    patterns = averaged_equations(spec, t_end=args.t_end)
    if args.format == "json":
        doc = {"model": spec.name, "t_end": args.t_end, "patterns": [
            {"from": t, "pattern": eq.pattern, "states": eq.states,
             "phases": [{"weight": str(w), "mode": mode} for w, mode in eq.phases],
             "rhs": [str(r) for r in eq.rhs]} for t, eq in patterns]}
        out.write(json.dumps(doc, indent=2) + "\n")
        return 0
    latex = args.format == "latex"
    fmt = sp.latex if latex else str
    c = "% " if latex else ""
    dot = (lambda n: rf"\dot{{{sp.latex(sp.Symbol(n))}}}") if latex else (lambda n: f"d{n}/dt")
    out.write(f"{c}model {spec.name}, state-space averaged (Middlebrook-Cuk): the conduction "
              f"patterns of an averaged run to t = {args.t_end:g} s\n")
    for t, eq in patterns:
        out.write(f"\n{c}from t = {t:.6g} s:\n")
        for k, (w, mode) in enumerate(eq.phases, 1):
            text = ", ".join(f"{n} {'on' if v else 'off'}" for n, v in mode.items())
            out.write(f"{c}phase {k}, weight {w}: {text}\n")
        out.write(f"{c}states: {', '.join(eq.states)}\n")
        for name, r in zip(eq.states, eq.rhs):
            out.write(f"{dot(name)} = {fmt(r)}\n")
    return 0


def _parse_samples(text):
    if text is None:
        return None
    if text == "events":
        return "events"
    try:
        k = int(text)
    except ValueError:
        k = 0
    if k < 2:
        raise ModelError(f"--samples {text!r}: expected an integer >= 2 or 'events'")
    return k


def _default_samples(args):
    """Without ``--out`` or ``--plot`` nothing prints the samples: the report and
    ``--json`` read the exact window statistics and the final state, so only the run's
    two ends are sampled."""
    from .simulation import DEFAULT_SAMPLES
    return DEFAULT_SAMPLES if (args.out or args.plot) else 2


def cmd_simulate(args, out) -> int:
    from .limits import OPTION, Limits
    from .progress import ProgressBar
    from .simulation import simulate
    overrides = _parse_set(args.set)
    window = _parse_window(args.window)
    samples = _parse_samples(args.samples)
    if samples is not None and args.dt is not None:
        raise ModelError("--samples and --dt: give one of them")
    signals = [s.strip() for s in args.signals.split(",") if s.strip()] if args.signals \
        else None
    if not (math.isfinite(args.rtol) and 1e-14 <= args.rtol < 1.0):
        raise ModelError(f"--rtol {args.rtol:g}: expected a tolerance in [1e-14, 1)")
    if not (math.isfinite(args.atol) and args.atol > 0.0):
        raise ModelError(f"--atol {args.atol:g}: expected a positive tolerance")
    spec = _load(args.model, overrides)
    from .results import check_output
    if args.out:
        check_output(args.out, "--out", (".csv", ".npz"))
    if args.plot:
        check_output(args.plot, "--plot", (".png", ".svg", ".pdf"))
    limits = Limits(**{k: getattr(args, k) for k in OPTION})
    bar = ProgressBar(args.t_end, delay=0.0 if args.progress else 1.0,
                      force=bool(args.progress))
    bar.enabled = bar.enabled and not args.quiet
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = simulate(spec, args.t_end, window=window, method=args.method,
                           rtol=args.rtol, atol=args.atol, solver=args.solver,
                           samples=samples or _default_samples(args), dt=args.dt,
                           signals=signals, limits=limits, progress=bar,
                           averaged=args.averaged)
        finally:
            bar.close()
    for w in caught:       # numpy's overflow chatter: the failure message says it better
        if not issubclass(w.category, RuntimeWarning):
            print(f"bg simulate: warning: {w.message}", file=sys.stderr)
    if not res.success:
        print(f"bg simulate: the run failed: {res.message}", file=sys.stderr)
    if args.out and res.success:
        res.to_file(args.out)
    if args.plot and res.success:
        from .plotting import plot_result
        plot_result(res, args.plot, signals, res.units)
    if args.json:
        out.write(res.to_json() + "\n")
    elif res.success:
        _report(res, spec, out)
    return 0 if res.success else 1


def _report(res, spec, out) -> None:
    ws = res.over()
    led = ws.ledger
    out.write(f"simulated '{spec.name}' to t = {res.t_end:g} s: {res.message}\n")
    for name, v in res.final.items():
        if "[" not in name and "." not in name:
            out.write(f"  {name:<12} final {v: .6g}\n")
    for el in spec.elements:     # co-energy variables of the storages
        key = {"I": f"{el.name}.f", "C": f"{el.name}.e"}.get(el.type)
        if key and key in ws.mean:
            out.write(f"  {key:<12} final {res.final[key]: .6g}   over [{ws.window[0]:g}, "
                      f"{ws.window[1]:g}] s: mean {ws.mean[key]: .6g}, rms {ws.rms[key]: .6g}, "
                      f"min {ws.min[key]: .6g}, max {ws.max[key]: .6g}\n")
    st = res.stats
    engine = st["engine"]
    if engine == "stiff":
        method = (getattr(res, "options", None) or {}).get("method", "Radau")
        engine += " (EXPRB segments)" if st.get("segments_compiled") else \
            f" ({'Radau' if method in ('auto', 'EXPRB') else method})"
    out.write(f"  engine {engine}: {st['n_mode_switches']} mode switches, "
              f"{st['n_events_located']} events located, {st['n_modes']} modes "
              f"({st['n_modes_derived']} derived), solve {st['solve_seconds']:.3g} s\n")
    eff = res.efficiency()
    if eff and eff["efficiency"] is not None:
        out.write(f"  efficiency: {eff['efficiency']:.4f} ({eff['definition']})\n")
    write_ledger(led, out, f"energy over [{led.t0:g}, {led.t1:g}] s (J)")


def write_ledger(led, out, title) -> None:
    """An energy ledger as ``bg simulate`` and ``bg steady`` print it."""
    out.write(f"{title}:\n")
    for name, part in (("supplied", led.supplied), ("dissipated", led.dissipated),
                       ("stored (change)", led.stored), ("lost in jumps", led.jumps),
                       ("ripple (change)", led.averaging)):
        items = ", ".join(f"{k} {v:.6g}" for k, v in part.items() if v != 0.0)
        if items:
            out.write(f"  {name:<16} {items}\n")
    out.write(f"  balance residual {led.residual:.3g} ({led.relative_residual():.2g} "
              "relative)\n")


MAX_GRID = 10001


def _parse_grid(text, option):
    parts = text.split(":")
    try:
        lo, hi, k = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        k = 0
    if len(parts) != 3 or not 1 <= k <= MAX_GRID or not (np.isfinite(lo) and np.isfinite(hi)) \
            or not lo <= hi or (k == 1) != (lo == hi):
        raise ModelError(f"{option} {text!r}: expected START:STOP:COUNT, finite, with "
                         f"START < STOP and 2 <= COUNT <= {MAX_GRID} (or START:START:1; "
                         f"a negative START as {option}=-6:6:13)")
    return np.linspace(lo, hi, k)


def cmd_regen(args, out) -> int:
    from .compiler import compile_model
    from .regen import regen_numbers
    overrides = _parse_set(args.set)
    angles = _parse_grid(args.angles, "--angles")
    speeds = _parse_grid(args.speeds, "--speeds")
    spec = _load(args.model, overrides)
    values = compile_model(spec).values()
    res = regen_numbers(spec, values, angles, speeds, port=args.port, drive=args.drive,
                        angle=args.angle)
    if args.json:
        out.write(json.dumps(res) + "\n")
        return 0
    ex = {k: (v if not isinstance(v, str) or len(v) <= 160 else
              f"(a closed form of {len(v)} characters: see --json)")
          for k, v in res["expressions"].items()}
    out.write(f"regeneration of '{spec.name}': port {res['port']} (electrical), drive "
              f"{res['drive']} (mechanical), at constant speed omega\n")
    out.write(f"  damping, leads open:    b_open  = {ex['damping_open']}\n"
              f"  damping, leads shorted: b_short = {ex['damping_short']}\n"
              f"  open-lead effort: {ex['port_open_effort']}\n")
    if ex["efficiency_gamma"] is not None:
        out.write(f"  quasi-static efficiency: eta(gamma) = {ex['efficiency_gamma']}\n")
    if res["angle"]:
        out.write(f"  over {res['angle']} in [{res['angles'][0]:g}, {res['angles'][-1]:g}], "
                  f"omega in [{res['speeds'][0]:g}, {res['speeds'][-1]:g}]: "
                  f"b_open {min(res['damping_open']):.6g} to {max(res['damping_open']):.6g}, "
                  f"b_short {min(res['damping_short']):.6g} to "
                  f"{max(res['damping_short']):.6g}\n")
    lo, hi = res["torque_range"]
    out.write(f"  torque at constant speed over the grid: {lo:.6g} to {hi:.6g}\n")
    if "max_damping" in res:
        m = res["max_damping"]
        out.write(f"  maximum damping at {res['angle']} = {m['angle']:.6g}: b_short "
                  f"{m['damping_short']:.6g}, b_open {m['damping_open']:.6g}\n")
    e = res["efficiency"]
    if e is None:
        out.write("  no quasi-static efficiency: another source loads the drive at rest, so "
                  "eta(gamma) depends on the speed\n")
        return 0
    at = f" at {res['angle']} = {e['angle_value']:g}" if res["angle"] else ""
    out.write(f"  efficiency peak{at}: eta* = {e['peak']['eta']:.6g} at gamma* = "
              f"{e['peak']['gamma']:.6g}\n")
    if "peak_over_angles" in e:
        out.write(f"  eta* over the angles: {e['peak_over_angles'][0]:.6g} to "
                  f"{e['peak_over_angles'][1]:.6g}\n")
    return 0


def _parser():
    ap = argparse.ArgumentParser(prog="bg", description="Bond-graph models: check, derive, "
                                 "simulate, regen. (In bash/zsh `bg` is also a builtin: run "
                                 "`bgsim ...`, `env bg ...` or `python -m bondgraph ...`.)")
    sub = ap.add_subparsers(dest="command", required=True)
    raw = argparse.RawDescriptionHelpFormatter
    c = sub.add_parser("check", help="validate, assign causality, list the states",
                       formatter_class=raw, epilog="example:\n  bgsim check "
                       "models/pwm_braking.yaml --mode Q=off")
    c.add_argument("model")
    c.add_argument("--mode", action="append", metavar="SWITCH=on|off",
                   help="switched models: the mode to show (default: all on)")
    e = sub.add_parser("equations", help="print the derived state equations",
                       formatter_class=raw, epilog="example:\n  bgsim equations "
                       "models/knee_full.yaml --format latex")
    e.add_argument("model")
    e.add_argument("--set", action="append", metavar="NAME=VALUE")
    e.add_argument("--format", choices=("text", "latex", "json"), default="text")
    e.add_argument("--averaged", action="store_true",
                   help="the state-space averaged model of the PWM switches (duty-weighted "
                        "phases), in the conduction pattern selected at the initial state")
    e.add_argument("--t-end", type=float, default=1.0, metavar="T",
                   help="with --averaged: print every conduction pattern an averaged run "
                        "to T s passes through (default %(default)g)")
    s = sub.add_parser("simulate", help="integrate from the model's initial values",
                       formatter_class=raw, epilog="examples:\n  bgsim simulate "
                       "models/knee_full.yaml --t-end 1 --window 0.5:1 --json\n  bgsim "
                       "simulate models/pwm_braking.yaml --set f_pwm=25600 --samples events "
                       "--signals Lm.f,Cuc.e --out run.csv --plot run.png")
    s.add_argument("model")
    s.add_argument("--set", action="append", metavar="NAME=VALUE")
    s.add_argument("--t-end", type=float, default=1.0)
    s.add_argument("--window", metavar="T0:T1",
                   help="window of the statistics, ledger and efficiency (default the run)")
    s.add_argument("--out", metavar="FILE.csv|FILE.npz",
                   help="write the samples (CSV: a header of names and units; NPZ: the "
                        "units as metadata)")
    s.add_argument("--plot", metavar="FILE.png|FILE.svg|FILE.pdf",
                   help="plot the signals (--signals, default the storages) against time; "
                        "with --samples events every switching edge is a vertical jump")
    s.add_argument("--json", action="store_true",
                   help="print the summary: final values, exact mean/rms/min/max of every "
                        "signal over the window, energy ledger, efficiency, stats")
    s.add_argument("--samples", metavar="N|events",
                   help="output samples: an even grid of N points (default 2001 with --out or "
                        "--plot; else only the two ends, as nothing prints them), or "
                        "'events': every interval end and mode change (pre and post)")
    s.add_argument("--dt", type=float, metavar="STEP", help="output samples every STEP s")
    s.add_argument("--signals", metavar="A,B,...",
                   help="evaluate and write only these signals")
    s.add_argument("--method", choices=("auto", "EXPRB", "Radau", "BDF", "LSODA"),
                   default="auto", help="stiff integrator (auto = EXPRB: compiled "
                   "exponential Rosenbrock steps for smooth modes, Radau for the others)")
    s.add_argument("--solver", choices=("auto", "exact", "stiff"), default="auto",
                   help="switched models: exact piecewise-affine or stiff engine")
    s.add_argument("--averaged", action="store_true",
                   help="run the state-space averaged model: the PWM switches' phases "
                        "weighted by their duty, no ripple (signals are period averages)")
    s.add_argument("--rtol", type=float, default=1e-9, metavar="R",
                   help="relative tolerance of the stiff integrator and of its energy "
                        "integrals (default %(default)g; the exact engine has none)")
    s.add_argument("--atol", type=float, default=1e-11, metavar="A",
                   help="absolute tolerance of the stiff integrator (default %(default)g)")
    s.add_argument("--quiet", action="store_true",
                   help="no progress bar (it shows on a terminal for runs over a second)")
    s.add_argument("--progress", action="store_true", help=argparse.SUPPRESS)
    from .limits import LIMIT_HELP, OPTION, Limits
    budget = s.add_argument_group("the run's budget (a run beyond one is refused up front, "
                                  "or stopped with a message naming the option)")
    for name, option in OPTION.items():
        budget.add_argument(option, type=int, default=getattr(Limits, name), metavar="N",
                            help=f"{LIMIT_HELP[name]} (default %(default)s)")
    r = sub.add_parser("regen", formatter_class=raw, epilog="example:\n  bgsim regen "
                       "models/knee_reduced.yaml --angle theta_k --angles 0:1.5:31",
                       help="regeneration manifold, damping bounds and the "
                       "quasi-static efficiency curve of a motor port")
    r.add_argument("model")
    r.add_argument("--set", action="append", metavar="NAME=VALUE")
    r.add_argument("--port", help="the electrical source (default: the source whose value "
                   "is a parameter in V or A)")
    r.add_argument("--drive", help="the mechanical source (default: the other source, or the "
                   "one whose value is not in V or A)")
    r.add_argument("--angle", help="the parameter or state the grid runs over (default: the "
                   "model's configuration state)")
    r.add_argument("--angles", default="0:1.5:31", metavar="START:STOP:COUNT",
                   help="the angle grid (default 0:1.5:31; a negative start: --angles=-1:1:21)")
    r.add_argument("--speeds", default="0:6:13", metavar="START:STOP:COUNT",
                   help="the speed grid (default 0:6:13)")
    r.add_argument("--json", action="store_true", help="print every number as JSON")
    from .draw import add_parser as add_draw_parser
    add_draw_parser(sub)
    from .steady_cli import add_parser as add_steady_parser
    add_steady_parser(sub)
    return ap


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt for SIGINT."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from .draw import cmd_draw
    from .steady_cli import cmd_steady
    handler = {"check": cmd_check, "equations": cmd_equations, "simulate": cmd_simulate,
               "regen": cmd_regen, "draw": cmd_draw, "steady": cmd_steady}[args.command]
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return handler(args, sys.stdout)
    except KeyboardInterrupt:
        print(f"bg {args.command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"bg {args.command}: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:          # `bg ... | head`: the reader left; say nothing
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except BondGraphError as exc:
        print(f"bg {args.command}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"bg {args.command}: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug, not bad input
        if os.environ.get("BG_DEBUG"):
            raise
        print(f"bg {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(set BG_DEBUG=1 for a traceback)", file=sys.stderr)
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

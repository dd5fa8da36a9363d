"""``bg steady``: the periodic steady state of a PWM-driven model (:mod:`bondgraph.steady`)."""
from __future__ import annotations

import argparse
import math
import sys

__all__ = ["add_parser", "cmd_steady"]

EXAMPLE = ("example:\n  bgsim steady models/pwm_braking.yaml --hold Cuc --set f_pwm=25600 "
           "--json")


def add_parser(sub) -> None:
    s = sub.add_parser("steady", formatter_class=argparse.RawDescriptionHelpFormatter,
                       epilog=EXAMPLE,
                       help="periodic steady state of a PWM-driven model (shooting on the "
                            "period map), with the period's exact statistics and ledger")
    s.add_argument("model")
    s.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override a parameter (repeatable)")
    s.add_argument("--hold", action="append", metavar="STORAGE[,STORAGE...]",
                   help="hold these slow states at their initial values (a large capacitor): "
                        "parameters of the steady state, not unknowns")
    s.add_argument("--tol", type=float, default=1e-10,
                   help="relative tolerance of the period map's fixed point (default "
                        "%(default)g)")
    s.add_argument("--max-iterations", type=int, default=30, metavar="N",
                   help="Newton steps at most (default %(default)s)")
    s.add_argument("--solver", choices=("auto", "exact", "stiff"), default="auto")
    s.add_argument("--method", choices=("Radau", "BDF", "LSODA"), default="Radau")
    s.add_argument("--rtol", type=float, default=1e-10, metavar="R",
                   help="stiff integrator's relative tolerance (default %(default)g)")
    s.add_argument("--atol", type=float, default=1e-12, metavar="A",
                   help="stiff integrator's absolute tolerance (default %(default)g)")
    s.add_argument("--out", metavar="FILE.csv|FILE.npz",
                   help="write the steady period's samples")
    s.add_argument("--json", action="store_true",
                   help="print the steady period's summary (as bg simulate --json) and the "
                        "steady state's own numbers")


def cmd_steady(args, out) -> int:
    from .cli import _load, _parse_set, write_ledger
    from .errors import ModelError
    from .results import check_output
    from .steady import SteadyStateError, periodic_steady_state
    if not (math.isfinite(args.tol) and 0.0 < args.tol < 1.0):
        raise ModelError(f"--tol {args.tol:g}: expected a tolerance in (0, 1)")
    if args.max_iterations < 1:
        raise ModelError(f"--max-iterations {args.max_iterations}: expected at least 1")
    if not (math.isfinite(args.rtol) and 1e-14 <= args.rtol < 1.0):
        raise ModelError(f"--rtol {args.rtol:g}: expected a tolerance in [1e-14, 1)")
    if not (math.isfinite(args.atol) and args.atol > 0.0):
        raise ModelError(f"--atol {args.atol:g}: expected a positive tolerance")
    overrides = _parse_set(args.set)
    hold = [h.strip() for item in (args.hold or []) for h in item.split(",") if h.strip()]
    spec = _load(args.model, overrides)
    if args.out:
        check_output(args.out, "--out", (".csv", ".npz"))
    try:
        ss = periodic_steady_state(spec, overrides=overrides, hold=hold, tol=args.tol,
                                   max_iterations=args.max_iterations, solver=args.solver,
                                   method=args.method, rtol=args.rtol, atol=args.atol)
    except SteadyStateError as exc:
        print(f"bg steady: {exc}", file=sys.stderr)
        return 1
    if args.out:
        ss.result.to_file(args.out)
    if args.json:
        import json
        out.write(json.dumps(ss.summary(), indent=2, allow_nan=True) + "\n")
        return 0
    res, ws = ss.result, ss.result.over()
    out.write(f"periodic steady state of '{spec.name}': period {ss.period:.6g} s, "
              f"{ss.iterations} Newton step{'s' if ss.iterations != 1 else ''}, residual "
              f"{ss.residual:.2g} relative\n")
    for name, v in ss.initial.items():
        note = f"   held; gains {ss.drift[name]:.6g} per period" if name in ss.drift else ""
        out.write(f"  {name:<12} at the period's start {v: .10g}{note}\n")
    for el in spec.elements:
        key = {"I": f"{el.name}.f", "C": f"{el.name}.e"}.get(el.type)
        if key and key in ws.mean:
            out.write(f"  {key:<12} over the period: mean {ws.mean[key]: .6g}, rms "
                      f"{ws.rms[key]: .6g}, min {ws.min[key]: .6g}, max {ws.max[key]: .6g}\n")
    eff = res.efficiency()
    if eff and eff["efficiency"] is not None:
        out.write(f"  efficiency: {eff['efficiency']:.4f} ({eff['definition']})\n")
    write_ledger(ws.ledger, out, "energy over one period (J)")
    return 0

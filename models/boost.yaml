# PWM boost converter: the circuit of the independent ngspice reference tests/reference/boost.py
# (same defaults as its BOOST_DEFAULTS).
#
#   Vin(+) --[R_L]-- n1 --[L]-->-- X --[D: V_f, R_d]-->-- OUT ---+--------+
#                                  |                             |        |
#                             Q (R_on), PWM                     C     R_load
#                                  |                             |        |
#   Vin(-) -----------------------+------------------------------+--------+  GND
#
# Bond graph: the input loop Vin, R_L, L is one 1-junction 'loop' feeding node X (a
# 0-junction); from X the low-side switch Q (a switched 1-junction with its channel
# resistance Ron) to ground, and the diode D (a diode switch on a 1-junction, conducting X ->
# OUT, its bonds' direction, with Rd: e = V_f + R_d*f) to the output node 'out' (a
# 0-junction) that holds the capacitor C and the load Rload. No body diode: i_L cannot reverse.
# Signals: L.f = i_L, C.e = v_out, X.e = v_x, Vin.p = input power, Rload.p = load power.
#
# R_leak: off-state leakage from X to ground (the switch's off-resistance; the reference
# netlist's switch and diode are 1e9 ohm when off, so 1e9 ohm is used here). Without it node X
# floats when Q and D are both off (DCM idle interval): its voltage, hence the diode's guard,
# would be undetermined. Effect on the results: it draws v_x^2/R_leak = ~6e-7 W while Q is off
# in CCM (v_x ~ 24 V), 1e-8 of the ~60 W input power, and carries i_L ~ Vin/R_leak = 1.2e-8 A
# while the converter idles in DCM (ngspice: the same order, through its two 1e9 ohm
# off-resistances): ~1e-8 relative to every mean, RMS and extreme the tests check. With it, the
# idle interval has the time constant L/R_leak = 1e-13 s (harmless for the exact engine).
# (The diode's own 1e9 ohm off-resistance X -> OUT in ngspice is not modelled: same order.)
#
# No 'efficiency:' entry: it needs a storage (energy into C over the energy from Vin), and in
# periodic steady state the capacitor's net energy is ~0. The converter's efficiency is
# (energy into Rload) / (energy from Vin), read from the ledger: dissipated['Rload'] /
# supplied['Vin'].
bondgraph: 1
name: boost
description: PWM boost converter, low-side switch and diode (tests/reference/boost.py).
parameters:
  Vin: {value: 12.0, unit: V}           # input voltage
  L: {value: 100.0e-6, unit: H}         # inductor
  R_L: {value: 0.05, unit: ohm}         # its series resistance
  C: {value: 100.0e-6, unit: F}         # output capacitor
  R_load: {value: 10.0, unit: ohm}      # load (10 ohm: CCM; >= 32 ohm: DCM at duty 0.5)
  R_on: {value: 0.01, unit: ohm}        # switch on-resistance
  V_f: {value: 0.7, unit: V}            # diode forward drop
  R_d: {value: 0.01, unit: ohm}         # diode on-resistance
  f_pwm: {value: 20000.0, unit: Hz}     # switching frequency
  duty: 0.5                             # fraction of each period the switch is on
  V_c0: {value: 0.0, unit: V}           # initial output (capacitor) voltage
  i_L0: {value: 0.0, unit: A}           # initial inductor current
  R_leak: {value: 1.0e9, unit: ohm}     # off-state leakage X -> ground (see above)
switches:
  Q: {kind: pwm, frequency: f_pwm, duty: duty, phase: 0}   # on during [kT, kT + duty T)
  D: {kind: diode}
elements:
  Vin:   {type: Se, value: Vin}
  loop:  {type: "1"}                                # Vin, R_L and L carry i_L
  RL:    {type: R, value: R_L}
  L:     {type: I, value: L, initial: L*i_L0}       # state p_L = L*i_L
  X:     {type: "0"}                                # switch node
  Q:     {type: "1", switch: Q}                     # low-side switch channel ...
  Ron:   {type: R, value: R_on}                     # ... and its on-resistance
  D:     {type: "1", switch: D}                     # diode X -> out ...
  Rd:    {type: R, law: e = V_f + R_d*f}            # ... forward drop and on-resistance
  Rleak: {type: R, value: R_leak}
  out:   {type: "0"}                                # output node
  C:     {type: C, value: C, initial: C*V_c0}       # state q_C = C*v_out
  Rload: {type: R, value: R_load}
bonds:
  - Vin -> loop
  - loop -> RL
  - loop -> L
  - loop -> X
  - X -> Q
  - Q -> Ron
  - X -> D
  - D -> Rd
  - D -> out
  - X -> Rleak
  - out -> C
  - out -> Rload

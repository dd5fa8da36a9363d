# PWM buck converter: high-side switch Q from the input to the switch node X, freewheeling
# diode D from ground to X, inductor L (series resistance R_L) from X to the output node,
# output capacitor C and load R_load.
#
#   Vin(+) --[Q: R_on]-- X --[R_L]--[L]-->-- out ---+--------+
#                        |                          |        |
#                  D (V_f, R_d), cathode at X       C     R_load
#                        |                          |        |
#   Vin(-) -------------+---------------------------+--------+  GND
#
# In continuous conduction the ideal output is duty*Vin; with the drops,
# v_out = (duty*Vin - (1 - duty)*V_f) / (1 + (duty*R_on + (1 - duty)*R_d + R_L)/R_load).
# Discontinuous conduction below the critical load current (1 - duty)*v_out/(2*L*f_pwm):
# at the defaults (10 ohm, 20 kHz, 100 uH) the converter is in CCM; R_load = 100 ohm is DCM.
# R_leak: off-state leakage from X to ground (both Q and D off: X would float).
bondgraph: 1
name: buck
description: PWM buck converter, high-side switch and freewheeling diode.
parameters:
  Vin: 24.0 V
  L: 100.0e-6 H
  R_L: 0.05 ohm
  C: 100.0e-6 F
  R_load: 10.0 ohm
  R_on: 0.01 ohm
  V_f: 0.7 V
  R_d: 0.01 ohm
  f_pwm: 20000.0 Hz
  duty: 0.5
  V_c0: 0.0 V
  i_L0: 0.0 A
  R_leak: 1.0e9 ohm
switches:
  Q: {kind: pwm, frequency: f_pwm, duty: duty, phase: 0}
elements:
  Vin:   {type: Se, value: Vin, at: in}
  in:    {type: "0"}
  Q:     {type: "1", switch: Q, between: [in, X]}    # the switch channel, in -> X ...
  Ron:   {type: R, value: R_on, at: Q}               # ... and its on-resistance
  D1:    {type: diode, anode: ground, cathode: X, V_f: V_f, R_d: R_d}
  X:     {type: "0"}
  Rleak: {type: R, value: R_leak, at: X}
  coil:  {type: "1", between: [X, out]}              # the inductor branch, X -> out
  RL:    {type: R, value: R_L, at: coil}
  L:     {type: I, value: L, initial: L*i_L0, at: coil}
  out:   {type: "0"}
  C:     {type: C, value: C, initial: C*V_c0, at: out}
  Rload: {type: R, value: R_load, at: out}

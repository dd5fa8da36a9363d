# A capacitor charged from V_s through a nonlinear (square-law) conductance, clamped at V_c
# by an ideal-ish diode (V_f = 0, R_d) into a source: the nonlinear switched circuit with a
# closed form of tests/test_nonlinear_engine.py.
#
#   V_s --[Rn: f = k e^2]-- out --+-- C
#                                 +--|>|-- cl = V_c
bondgraph: 1
name: clamped_rc
parameters:
  V_s: 10.0 V
  k: 0.02
  C: 1.0e-3 F
  V_c: 6.0 V
  V_f: 0.0 V
  R_d: 0.01 ohm
  v0: 1.0 V
elements:
  Vs:  {type: Se, value: V_s, at: in}
  in:  {type: "0"}
  nl:  {type: "1", between: [in, out]}
  Rn:  {type: R, law: f = k*e^2, at: nl}
  out: {type: "0"}
  Cap: {type: C, value: C, initial: C*v0, at: out}
  D1:  {type: diode, anode: out, cathode: cl, V_f: V_f, R_d: R_d}
  cl:  {type: "0"}
  Vc:  {type: Se, value: V_c, at: cl}

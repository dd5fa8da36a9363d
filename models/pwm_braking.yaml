# Tucker & Fite (2010), Fig. 6 on the dynamometer: the reduced knee (Fig. 4) at a fixed knee
# angle theta_k, driven at an imposed speed omega_k, braked by PWM through half of an
# H-bridge into an ultracapacitor Cuc. The motor (back-EMF keq*omega_k, Rm, Lm) is between
# terminals A and B, current out of A. Low-side MOSFETs Q1, Q2 on one PWM command Q, with
# body diodes DQ1, DQ2; the other half-bridge's body diodes D3, D4 to the rail. Diodes:
# ideal switch, drop V_f, resistance R_d. Devices and at/between expand to primitives
# (docs/model-format.md), written out in tests/reference/pwm_braking_primitives.yaml.
# R_leak: the bridge's off-state leakage, each terminal to ground (else they float).
bondgraph: 1
name: pwm_braking
description: Reduced knee at imposed speed, PWM half-bridge braking into an ultracapacitor.
include: tucker_fite/table1.yaml
parameters:
  theta_k: 0.852 rad                    # mid-range: maximum keq (Fig. 5)
  omega_k: 4.0 rad/s                    # imposed knee speed (dynamometer)
  f_pwm: 6400.0 Hz                      # the paper's Fig. 9 frequency
  duty: 0.5                             # fraction of each period the MOSFETs are on
  # not in the paper (chosen, and overridable): the bridge, the storage, the start
  R_on: 0.05 ohm                        # MOSFET channel on-resistance
  V_f: 0.7 V                            # diode forward drop
  R_d: 0.01 ohm                         # diode on-resistance
  C_uc: 10.0 F                          # ultracapacitor
  V_uc0: 12.0 V                         # its initial voltage
  R_leak: 1.0e7 ohm                     # off-state leakage
  i0: 0.0 A                             # initial coil current
  # eqs. 1, 2, 5-8
  alpha: alpha_o - theta_k
  k_theta: sqrt(L1^2 + L2^2 - 2*L1*L2*cos(alpha)) / (L1*L2*sin(alpha))
  Jeq: Jk + (1/k_theta)^2 * (ml + (1/kl)^2 * Jm)
  beq: bk + (1/k_theta)^2 * (bl + (1/kl)^2 * bm)
  keq: kt / (kl*k_theta)
switches:
  Q: {kind: pwm, frequency: f_pwm, duty: duty, phase: 0}
efficiency: {stored_in: Cuc, supplied_by: omega_k}
elements:
  omega_k: {type: Sf, value: omega_k, at: knee}          # the dynamometer
  knee:    {type: "1"}
  Jeq:     {type: I, value: Jeq, initial: Jeq*omega_k, at: knee}
  beq:     {type: R, value: beq, at: knee}
  keq:     {type: GY, modulus: keq, between: [knee, coil]}
  coil:    {type: "1", between: [B, A]}                  # the motor, from B to A
  Rm:      {type: R, value: Rm, at: coil}
  Lm:      {type: I, value: Lm, initial: Lm*i0, at: coil}
  A:       {type: "0"}                                   # circuit nodes; ground: reference
  B:       {type: "0"}
  rail:    {type: "0"}
  Q1:      {type: mosfet, drain: A, source: ground, gate: Q, R_on: R_on, V_f: V_f, R_d: R_d}
  Q2:      {type: mosfet, drain: B, source: ground, gate: Q, R_on: R_on, V_f: V_f, R_d: R_d}
  D3:      {type: diode, anode: A, cathode: rail, V_f: V_f, R_d: R_d}
  D4:      {type: diode, anode: B, cathode: rail, V_f: V_f, R_d: R_d}
  Cuc:     {type: C, value: C_uc, initial: C_uc*V_uc0, at: rail}
  leakA:   {type: R, value: R_leak, at: A}
  leakB:   {type: R, value: R_leak, at: B}

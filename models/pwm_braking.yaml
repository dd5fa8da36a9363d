# Tucker & Fite (2010), Fig. 6 on the dynamometer: the reduced knee (Fig. 4) at a fixed
# knee angle theta_k, driven at an imposed knee speed omega_k, braked by PWM through half
# of an H-bridge into an ultracapacitor Cuc on the rail. The motor (back-EMF keq*omega_k,
# Rm, Lm) is between terminals A and B, current positive out of A. Low-side MOSFETs Q1, Q2
# on one PWM command Q, each with its body diode (DQ1, DQ2); the other half-bridge's body
# diodes D3, D4 to the rail. A diode: ideal switch, forward drop V_f, on-resistance R_d.
# The devices expand to primitives (docs/model-format.md), written out in
# tests/reference/pwm_braking_primitives.yaml.
# R_leak: the bridge's off-state leakage (as in the ngspice reference netlist), from each
# motor terminal to ground: without it the terminals float when every switch is off.
# Values not given by the paper (chosen, and overridable): R_on, V_f, R_d, C_uc, V_uc0, R_leak.
bondgraph: 1
name: pwm_braking
description: Reduced knee at imposed speed, PWM half-bridge braking into an ultracapacitor.
parameters:
  # Table I
  L1: {value: 0.303, unit: m}
  L2: {value: 0.064, unit: m}
  alpha_o: {value: 2.21, unit: rad}
  kt: {value: 6.03e-2, unit: N m/A}
  kl: {value: 3.2e-4, unit: m/rad}
  Lm: {value: 3.29e-4, unit: H}
  Rm: {value: 1.6, unit: ohm}
  Jm: {value: 1.46e-5, unit: kg m^2}
  ml: {value: 1.04, unit: kg}
  Jk: {value: 0.15, unit: kg m^2}
  bm: {value: 6.2e-5, unit: N m s/rad}
  bl: {value: 0.0, unit: kg/s}
  bk: {value: 0.0, unit: N m s/rad}
  # operating point
  theta_k: {value: 0.852, unit: rad}    # mid-range: maximum keq (Fig. 5)
  omega_k: {value: 4.0, unit: rad/s}    # imposed knee speed (dynamometer)
  f_pwm: {value: 6400.0, unit: Hz}      # the paper's Fig. 9 frequency
  duty: 0.5                             # fraction of each period the MOSFETs are on
  # bridge and storage (not in the paper)
  R_on: {value: 0.05, unit: ohm}        # MOSFET channel on-resistance
  V_f: {value: 0.7, unit: V}            # diode forward drop
  R_d: {value: 0.01, unit: ohm}         # diode on-resistance
  C_uc: {value: 10.0, unit: F}          # ultracapacitor
  V_uc0: {value: 12.0, unit: V}         # its initial voltage
  R_leak: {value: 1.0e7, unit: ohm}     # off-state leakage, terminal to ground
  i0: {value: 0.0, unit: A}             # initial coil current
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
  # mechanics: the dynamometer imposes the knee speed
  omega_k: {type: Sf, value: omega_k}
  knee:    {type: "1"}
  Jeq:     {type: I, value: Jeq, initial: Jeq*omega_k}
  beq:     {type: R, value: beq}
  keq:     {type: GY, modulus: keq}
  # motor coil
  coil:    {type: "1"}
  Rm:      {type: R, value: Rm}
  Lm:      {type: I, value: Lm, initial: Lm*i0}
  # circuit nodes (ground is the reference)
  A:       {type: "0"}
  B:       {type: "0"}
  rail:    {type: "0"}
  # the bridge: low-side MOSFETs with their body diodes, the other half's diodes
  Q1: {type: mosfet, drain: A, source: ground, gate: Q, R_on: R_on, V_f: V_f, R_d: R_d}
  Q2: {type: mosfet, drain: B, source: ground, gate: Q, R_on: R_on, V_f: V_f, R_d: R_d}
  D3: {type: diode, anode: A, cathode: rail, V_f: V_f, R_d: R_d}
  D4: {type: diode, anode: B, cathode: rail, V_f: V_f, R_d: R_d}
  Cuc:     {type: C, value: C_uc, initial: C_uc*V_uc0}
  leakA:   {type: R, value: R_leak}
  leakB:   {type: R, value: R_leak}
bonds:
  - omega_k -> knee
  - knee -> Jeq
  - knee -> beq
  - knee -> keq
  - keq -> coil
  - coil -> Rm
  - coil -> Lm
  - coil -> A
  - B -> coil
  - Q1                # a device stands for its bonds (a MOSFET's body diode is DQ1)
  - Q2
  - DQ1
  - DQ2
  - D3
  - D4
  - rail -> Cuc
  - A -> leakA
  - B -> leakB

# Tucker & Fite (2010), Fig. 4: the reduced knee at a fixed knee angle theta_k.
# Jeq, beq and keq are computed inside the file from eqs. 5-8.
bondgraph: 1
name: knee_reduced
description: Fig. 4 reduced bond graph; eqs. 9-10 at a fixed knee angle.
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
  theta_k: {value: 0.75, unit: rad}     # the fixed knee angle
  # eqs. 1, 2, 5: linkage Jacobian; eqs. 6-8: equivalent parameters
  alpha: alpha_o - theta_k
  k_theta: sqrt(L1^2 + L2^2 - 2*L1*L2*cos(alpha)) / (L1*L2*sin(alpha))
  Jeq: Jk + (1/k_theta)^2 * (ml + (1/kl)^2 * Jm)
  beq: bk + (1/k_theta)^2 * (bl + (1/kl)^2 * bm)
  keq: kt / (kl*k_theta)
  # Inputs and initial values (not in the paper; override with --set)
  V: {value: 0.0, unit: V}
  tau_ext: {value: 10.0, unit: N m}
  i0: {value: 0.0, unit: A}
  omega0: {value: 0.0, unit: rad/s}
elements:
  V:       {type: Se, value: V}
  coil:    {type: "1"}
  Rm:      {type: R, value: Rm}
  Lm:      {type: I, value: Lm, initial: Lm*i0}
  keq:     {type: GY, modulus: keq}
  knee:    {type: "1"}
  Jeq:     {type: I, value: Jeq, initial: Jeq*omega0}
  beq:     {type: R, value: beq}
  tau_ext: {type: Se, value: tau_ext}
bonds:
  - V -> coil
  - coil -> Rm
  - coil -> Lm
  - coil -> keq
  - keq -> knee
  - knee -> Jeq
  - knee -> beq
  - tau_ext -> knee

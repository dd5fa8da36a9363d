# Tucker & Fite (2010), Fig. 4: the reduced knee at a fixed knee angle theta_k.
# Jeq, beq and keq are computed inside the file from eqs. 5-8.
bondgraph: 1
name: knee_reduced
description: Fig. 4 reduced bond graph; eqs. 9-10 at a fixed knee angle.
include: tucker_fite/table1.yaml       # Table I
parameters:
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

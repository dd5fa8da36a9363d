# Tucker & Fite (2010), Fig. 2: the knee of the transfemoral prosthesis, exactly.
# Brushed DC motor (Maxon RE40) -> ball screw -> three-bar linkage -> knee.
# Sign convention (docs/knee_physics.md): positive V drives positive knee speed;
# the MTF modulus is k_theta = dtheta_k/dx of eq. 5 (positive magnitude), so
# knee speed = k_theta * ball-nut speed and ball-screw force F = k_theta * tau (eq. 4).
# Jm, ml and Jk are rigidly coupled: 'state: true' on Jk makes the knee's momentum the
# state (p_Jk = Jk*omega; Jm and ml take derivative causality), so the states are the
# paper's variables i, omega and theta_k (eqs. 9-10).
bondgraph: 1
name: knee_full
description: Fig. 2 bond graph with the configuration-dependent linkage Jacobian (eqs. 1, 2, 5).
include: tucker_fite/table1.yaml       # Table I
parameters:
  # Inputs and initial values (not in the paper; override with --set)
  V: {value: 0.0, unit: V}              # motor terminal voltage (0: leads shorted)
  tau_ext: {value: 10.0, unit: N m}     # torque imposed at the knee
  theta0: {value: 0.3, unit: rad}       # initial knee angle
  i0: {value: 0.0, unit: A}             # initial coil current
  omega0: {value: 0.0, unit: rad/s}     # initial knee speed
signals:
  theta_k: {integral_of: knee, initial: theta0}
elements:
  V:       {type: Se, value: V}
  coil:    {type: "1"}
  Rm:      {type: R, value: Rm}
  Lm:      {type: I, value: Lm, initial: Lm*i0}
  kt:      {type: GY, modulus: kt}
  rotor:   {type: "1"}
  Jm:      {type: I, value: Jm}
  bm:      {type: R, value: bm}
  kl:      {type: TF, modulus: kl}
  nut:     {type: "1"}
  ml:      {type: I, value: ml}
  bl:      {type: R, value: bl}
  k_theta:
    type: MTF
    modulus: sqrt(L1^2 + L2^2 - 2*L1*L2*cos(alpha_o - theta_k)) / (L1*L2*sin(alpha_o - theta_k))
  knee:    {type: "1"}
  Jk:      {type: I, value: Jk, initial: Jk*omega0, state: true}   # the knee carries the state
  bk:      {type: R, value: bk}
  tau_ext: {type: Se, value: tau_ext}
bonds:
  - V -> coil
  - coil -> Rm
  - coil -> Lm
  - coil -> kt
  - kt -> rotor
  - rotor -> Jm
  - rotor -> bm
  - rotor -> kl
  - kl -> nut
  - nut -> ml
  - nut -> bl
  - nut -> k_theta
  - k_theta -> knee
  - knee -> Jk
  - knee -> bk
  - tau_ext -> knee

# The full Fig. 2 knee (configuration-dependent MTF) released from full extension under
# gravity, its swing braked by the PWM half-bridge of pwm_braking.yaml into the ultracapacitor.
# Thigh held horizontal: gravity torque on the shank m_s*g*l_s*cos(theta_k) swings it down.
# Tucker & Fite (2010), Fig. 2: the knee of the transfemoral prosthesis, exactly.
# Brushed DC motor (Maxon RE40) -> ball screw -> three-bar linkage -> knee.
# Sign convention (docs/knee_physics.md): positive knee speed drives positive current out of
# motor terminal A; k_theta is the positive magnitude of eq. 5.
bondgraph: 1
name: pwm_swing
description: Fig. 2 knee swinging under gravity, braked by PWM into an ultracapacitor.
include: tucker_fite/table1.yaml       # Table I
parameters:
  # Inputs and initial values (not in the paper; override with --set)
  theta0: {value: 0.0, unit: rad}       # released from full extension
  m_s: {value: 2.4, unit: kg}           # shank and foot mass (not in the paper)
  l_s: {value: 0.25, unit: m}           # knee to their centre of mass
  g: {value: 9.81, unit: m/s^2}
  f_pwm: {value: 6400.0, unit: Hz}
  duty: 0.5
  R_on: {value: 0.05, unit: ohm}
  V_f: {value: 0.7, unit: V}
  R_d: {value: 0.01, unit: ohm}
  C_uc: {value: 10.0, unit: F}
  V_uc0: {value: 12.0, unit: V}
  R_leak: {value: 1.0e7, unit: ohm}
  i0: {value: 0.0, unit: A}             # initial coil current
  omega0: {value: 0.0, unit: rad/s}     # initial knee speed
switches:
  Q: {kind: pwm, frequency: f_pwm, duty: duty, phase: 0}
  DQ1: {kind: diode}
  DQ2: {kind: diode}
  D3: {kind: diode}
  D4: {kind: diode}
efficiency: {stored_in: Cuc, supplied_by: gravity}
signals:
  theta_k: {integral_of: knee, initial: theta0}
elements:
  gravity: {type: Se, value: m_s*g*l_s*cos(theta_k)}   # modulated by the knee angle
  knee:    {type: "1"}
  Jk:      {type: I, value: Jk, initial: Jk*omega0, state: true}   # the knee's variables
  bk:      {type: R, value: bk}
  k_theta:   # power flows knee -> motor here, so the modulus is dx/dtheta_k = 1/k_theta
    type: MTF
    modulus: L1*L2*sin(alpha_o - theta_k) / sqrt(L1^2 + L2^2 - 2*L1*L2*cos(alpha_o - theta_k))
  nut:     {type: "1"}
  ml:      {type: I, value: ml}
  bl:      {type: R, value: bl}
  kl:      {type: TF, modulus: 1/kl}   # motor speed = nut speed / kl
  rotor:   {type: "1"}
  Jm:      {type: I, value: Jm}
  bm:      {type: R, value: bm}
  kt:      {type: GY, modulus: kt}
  coil:    {type: "1"}
  Rm:      {type: R, value: Rm}
  Lm:      {type: I, value: Lm, initial: Lm*i0}
  A:       {type: "0"}
  B:       {type: "0"}
  rail:    {type: "0"}
  Q1:      {type: "1", switch: Q}
  Ron1:    {type: R, value: R_on}
  Q2:      {type: "1", switch: Q}
  Ron2:    {type: R, value: R_on}
  DQ1:     {type: "1", switch: DQ1}
  RdQ1:    {type: R, law: e = V_f + R_d*f}
  DQ2:     {type: "1", switch: DQ2}
  RdQ2:    {type: R, law: e = V_f + R_d*f}
  D3:      {type: "1", switch: D3}
  Rd3:     {type: R, law: e = V_f + R_d*f}
  D4:      {type: "1", switch: D4}
  Rd4:     {type: R, law: e = V_f + R_d*f}
  Cuc:     {type: C, value: C_uc, initial: C_uc*V_uc0}
  leakA:   {type: R, value: R_leak}
  leakB:   {type: R, value: R_leak}
bonds:
  - gravity -> knee
  - knee -> Jk
  - knee -> bk
  - knee -> k_theta
  - k_theta -> nut
  - nut -> ml
  - nut -> bl
  - nut -> kl
  - kl -> rotor
  - rotor -> Jm
  - rotor -> bm
  - rotor -> kt
  - kt -> coil
  - coil -> Rm
  - coil -> Lm
  - coil -> A
  - B -> coil
  - A -> Q1
  - Q1 -> Ron1
  - B -> Q2
  - Q2 -> Ron2
  - DQ1 -> A
  - DQ1 -> RdQ1
  - DQ2 -> B
  - DQ2 -> RdQ2
  - A -> D3
  - D3 -> rail
  - D3 -> Rd3
  - B -> D4
  - D4 -> rail
  - D4 -> Rd4
  - rail -> Cuc
  - A -> leakA
  - B -> leakB

# Tucker & Fite (2010), Table I: the knee prosthesis's parameters, as the paper gives them.
# Included by the knee models (include: tucker_fite/table1.yaml).
bondgraph: 1
description: Table I of Tucker & Fite (2010), the regenerative knee prosthesis.
parameters:
  L1: {value: 0.303, unit: m}               # linkage lengths (eq. 1)
  L2: {value: 0.064, unit: m}
  alpha_o: {value: 2.21, unit: rad}         # linkage angle at full extension (eq. 2)
  kt: {value: 6.03e-2, unit: N m/A}         # motor torque constant
  kl: {value: 3.2e-4, unit: m/rad}          # ball-screw lead
  Lm: {value: 3.29e-4, unit: H}             # motor coil
  Rm: {value: 1.6, unit: ohm}
  Jm: {value: 1.46e-5, unit: kg m^2}        # motor inertia
  ml: {value: 1.04, unit: kg}               # linear (ball-screw) mass
  Jk: {value: 0.15, unit: kg m^2}           # knee inertia
  bm: {value: 6.2e-5, unit: N m s/rad}      # damping: motor, linear, knee
  bl: {value: 0.0, unit: kg/s}
  bk: {value: 0.0, unit: N m s/rad}

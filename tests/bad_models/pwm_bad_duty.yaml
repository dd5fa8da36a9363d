bondgraph: 1
name: pwm_bad_duty
parameters: {E: 1.0, R: 1.0, L: 1e-3}
switches:
  Q: {kind: pwm, frequency: 1000, duty: 1.5}
elements:
  S: {type: Se, value: E}
  Q: {type: "1", switch: Q}
  R: {type: R, value: R}
  L: {type: I, value: L}
bonds: [S -> Q, Q -> R, Q -> L]

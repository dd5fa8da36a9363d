bondgraph: 1
name: non_finite_parameter
parameters: {E: 1.0, R: .nan}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

bondgraph: 1
name: division_by_zero
parameters: {E: 1.0, R: 1/0}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

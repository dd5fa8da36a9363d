bondgraph: 1
name: missing_parameter
parameters: {E: 1.0}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R_load}
bonds: [S -> R]

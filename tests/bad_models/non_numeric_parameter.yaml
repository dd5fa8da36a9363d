bondgraph: 1
name: non_numeric_parameter
parameters: {E: 1.0, R: twelve ohms}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

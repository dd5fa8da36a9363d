bondgraph: 1
name: bond_to_nothing
parameters: {E: 1.0, R: 1.0}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R, R -> ghost]

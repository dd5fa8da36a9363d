bondgraph: 1
name: negative_resistance
parameters: {E: 1.0, R: -2.0, L: 1e-3}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  L: {type: I, value: L}
bonds: [S -> j, j -> R, j -> L]

bondgraph: 1
name: zero_inductance
parameters: {E: 1.0, R: 1.0, L: 0}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  L: {type: I, value: L}
bonds: [S -> j, j -> R, j -> L]

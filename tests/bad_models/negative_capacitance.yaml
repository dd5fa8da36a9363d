bondgraph: 1
name: negative_capacitance
parameters: {E: 1.0, R: 1.0, C: -1e-6}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]

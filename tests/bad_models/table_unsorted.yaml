bondgraph: 1
name: table_unsorted
parameters: {E: 1.0, R: 1.0, L: 1e-3}
switches:
  T: {kind: table, times: [0.6, 0.2], states: [1, 0]}
elements:
  S: {type: Se, value: E}
  T: {type: "1", switch: T}
  R: {type: R, value: R}
  L: {type: I, value: L}
bonds: [S -> T, T -> R, T -> L]

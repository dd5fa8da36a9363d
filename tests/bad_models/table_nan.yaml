bondgraph: 1
name: table_nan
parameters: {E: 1.0, R: 2.0, C: 0.5}
elements:
  S: {type: Se, value: E}
  j: {type: "1", switch: T}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]
switches:
  T: {kind: table, times: [0.0, .nan], states: [1, 0]}

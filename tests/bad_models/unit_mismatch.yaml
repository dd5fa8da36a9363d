bondgraph: 1
name: unit_mismatch
parameters:
  E: {value: 1.0, unit: V}
  R: {value: 2.0, unit: kg}
  L: {value: 1e-3, unit: H}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  L: {type: I, value: L}
bonds: [S -> j, j -> R, j -> L]

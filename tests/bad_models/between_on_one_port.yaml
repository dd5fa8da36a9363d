bondgraph: 1
name: between_on_one_port
parameters: {E: 1.0, R: 2.0, L: 1e-3}
elements:
  S: {type: Se, value: E, at: j}
  j: {type: "1"}
  R: {type: R, value: R, between: [j, ground]}
  L: {type: I, value: L, at: j}

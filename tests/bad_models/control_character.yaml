bondgraph: 1
name: controlcharacter
parameters: {E: 1.0, R: 2.0, C: 0.5}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]

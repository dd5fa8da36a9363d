bondgraph: 1
name: duplicate_element
parameters: {E: 1.0, R: 1.0}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
  R: {type: R, value: E}
bonds: [S -> R]

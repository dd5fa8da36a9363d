bondgraph: 1
name: unknown_element_type
parameters: {E: 1.0}
elements:
  S: {type: Se, value: E}
  X: {type: Q, value: E}
bonds: [S -> X]

bondgraph: 1
name: unknown_parameter_field
parameters: 
  E: 1.0
  R: {value: 2.0, unti: ohm}
  C: 0.5
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]

bondgraph: 1
name: expression_unknown_function
parameters: {E: 1.0, R: "eval(E)"}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

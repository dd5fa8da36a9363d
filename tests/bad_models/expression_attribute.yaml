bondgraph: 1
name: expression_attribute
parameters: {E: 1.0, R: "os.system"}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

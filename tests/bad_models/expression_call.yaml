bondgraph: 1
name: expression_call
parameters: {E: "__import__('os').system('echo pwned')", R: 1.0}
elements:
  S: {type: Se, value: E}
  R: {type: R, value: R}
bonds: [S -> R]

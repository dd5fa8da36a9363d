bondgraph: 1
name: zero_modulus
parameters: {E: 1.0, R: 1.0, m: 0.0}
elements:
  S: {type: Se, value: E}
  T: {type: TF, modulus: m}
  R: {type: R, value: R}
bonds: [S -> T, T -> R]

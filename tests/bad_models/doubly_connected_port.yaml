# a transformer with two bonds into port 1
bondgraph: 1
name: doubly_connected_port
parameters: {E: 1.0, R: 1.0, m: 2.0}
elements:
  S1: {type: Se, value: E}
  S2: {type: Se, value: E}
  T: {type: TF, modulus: m}
  R: {type: R, value: R}
bonds: [S1 -> T, S2 -> T, T -> R]

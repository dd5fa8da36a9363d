# a voltage source across a resistor whose law e = f^2 has no unique inverse
bondgraph: 1
name: non_monotone_law
parameters: {E: 1.0, k: 1.0}
elements:
  S: {type: Se, value: E}
  R: {type: R, law: e = k*f^2}
bonds: [S -> R]

# E -[R1]- node n -[R2 to ground]; n -[R3 + L]: an algebraic loop through R1 and R2,
# singular at R1 + R2 = 0 (R2 is an active element that opts in to a negative value)
bondgraph: 1
name: singular_loop
parameters: {E: 10.0, R1: 1.0, R2: -1.0, R3: 3.0, L: 0.1}
elements:
  E: {type: Se, value: E}
  a: {type: "1"}
  R1: {type: R, value: R1}
  n: {type: "0"}
  R2: {type: R, value: R2, allow_negative: true}
  b: {type: "1"}
  R3: {type: R, value: R3}
  L: {type: I, value: L}
bonds: [E -> a, a -> R1, a -> n, n -> R2, n -> b, b -> R3, b -> L]

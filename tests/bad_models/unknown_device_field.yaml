bondgraph: 1
name: unknown_device_field
parameters: {E: 1.0, R: 2.0, C: 0.5}
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
  D1: {type: diode, anode: j, cathode: ground, Vf: 0.7, R_d: 0.01}
bonds: [S -> j, j -> R, j -> C]

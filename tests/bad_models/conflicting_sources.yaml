# two flow sources impose the flow of one 1-junction
bondgraph: 1
name: conflicting_sources
parameters: {F1: 1.0, F2: 2.0, R: 1.0}
elements:
  S1: {type: Sf, value: F1}
  S2: {type: Sf, value: F2}
  j: {type: "1"}
  R: {type: R, value: R}
bonds: [S1 -> j, S2 -> j, j -> R]

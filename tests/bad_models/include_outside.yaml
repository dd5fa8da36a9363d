bondgraph: 1
name: include_outside
include: ../../models/tucker_fite/table1.yaml
elements:
  S: {type: Se, value: Rm, at: j}
  j: {type: "1"}
  R: {type: R, value: Rm, at: j}
  L: {type: I, value: Lm, at: j}

bondgraph: 1
name: python_tag
parameters: 
  E: !!python/object/apply:os.system ['true']
  R: 2.0
  C: 0.5
elements:
  S: {type: Se, value: E}
  j: {type: "1"}
  R: {type: R, value: R}
  C: {type: C, value: C}
bonds: [S -> j, j -> R, j -> C]

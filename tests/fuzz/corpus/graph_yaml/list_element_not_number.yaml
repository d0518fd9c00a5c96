# expect: 7:30: node 'm': parameter 'matrix' of op 'affine': element 3 must be a number, got 'x'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - id: m
    op: affine
    inputs: [read]
    params: { matrix: [1, 0, "${in}", 1] }

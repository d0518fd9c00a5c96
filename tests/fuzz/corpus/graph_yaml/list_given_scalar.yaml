# expect: 4:60: parameter 'matrix' of op 'affine' must be a list of numbers such as [1, 2], got '5'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: m, op: affine, inputs: [read], params: { matrix: 5 } }

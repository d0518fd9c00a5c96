# expect: 4:72: parameter 'scale' of op 'affine' must be between 0 and 10, got 12.5
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: m, op: affine, inputs: [read], params: { matrix: [1], scale: 12.5 } }

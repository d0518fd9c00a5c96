# expect: 4:59: node 'h': params: duplicate key 'step'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: h, op: half, inputs: [read], params: { step: 1, step: 2 } }

# expect: 4:59: node 'half': parameter 'step' of op 'half' must be at least 1, got 0
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: half, op: half, inputs: [read], params: { step: 0 } }

# expect: 4:59: parameter 'step' of op 'half' must be an integer, got '2.5'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: half, op: half, inputs: [read], params: { step: 2.5 } }

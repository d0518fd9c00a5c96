# expect: 7:21: node 'half': parameter 'step' of op 'half' must be an integer, got 'two'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - id: half
    op: half
    inputs: [read]
    params: { step: two }

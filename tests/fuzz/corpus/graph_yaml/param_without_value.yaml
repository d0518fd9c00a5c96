# expect: 7:21: node 'write': parameter 'path' of op 'sink' has no value (expected a string)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - id: write
    op: sink
    inputs: [read]
    params: { path: }

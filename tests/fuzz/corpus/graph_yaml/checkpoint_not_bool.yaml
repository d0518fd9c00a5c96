# expect: 5:17: node 'out': checkpoint must be true or false, got
nodes:
  - { id: read, op: src, params: { path: scan.pfm } }
  - id: out
    checkpoint: sometimes
    op: sink
    inputs: [read]
    params: { path: out.pfm }

# expect: 4:55: node 'half': checkpoint: true needs a serial (or ordered) operator that has inputs, and op 'half' is parallel
nodes:
  - { id: read, op: src, params: { path: scan.pfm } }
  - { id: half, op: half, inputs: [read], checkpoint: true }

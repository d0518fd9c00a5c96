# expect: 4:48: node 'h': params must be a map, got a list
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: h, op: half, inputs: [read], params: [step, 2] }

# expect: 5:33: node 'h': input 'in' comes from node 'w' (sink), which has no outputs
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: w, op: sink, inputs: [read], params: { path: o } }
  - { id: h, op: half, inputs: [w] }

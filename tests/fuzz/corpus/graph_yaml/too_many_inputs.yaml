# expect: 5:39: node 'half': op 'half' takes 1 input (in: tile), got 2
nodes:
  - { id: a, op: src, params: { path: "${in}" } }
  - { id: b, op: src, params: { path: "${in}" } }
  - { id: half, op: half, inputs: [a, b] }

# expect: 4:11: node 'm': op 'merge' takes 2 inputs (a: tile, b: tile), got 1
nodes:
  - { id: a, op: src, params: { path: "${in}" } }
  - { id: m, op: merge, inputs: a }

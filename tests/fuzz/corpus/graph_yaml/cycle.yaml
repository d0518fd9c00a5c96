# expect: 4:11: cycle: a -> b -> a
nodes:
  - { id: s, op: src, params: { path: "${in}" } }
  - { id: a, op: merge, inputs: [s, b] }
  - { id: b, op: half, inputs: [a] }

# expect: 3:11: cycle: a -> a
nodes:
  - { id: a, op: half, inputs: [a] }

# expect: 3:26: node #1: duplicate key 'op'
nodes:
  - { id: read, op: src, op: half, params: { path: "${in}" } }

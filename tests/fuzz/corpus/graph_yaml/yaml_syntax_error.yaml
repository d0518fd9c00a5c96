# expect: 4:3: YAML syntax error: illegal block entry
nodes:
  - { id: read, op: src, params: { path: "${in}" }
  - { id: half, op: half, inputs: [read] }

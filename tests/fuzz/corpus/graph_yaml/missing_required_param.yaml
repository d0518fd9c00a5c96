# expect: 4:5: node 'write': missing required parameter 'path' (string: test parameter) of op 'sink'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: write, op: sink, inputs: [read] }

# expect: 4:32: node 'b': op 'src' is a source and takes no inputs, got 1
nodes:
  - { id: a, op: src, params: { path: "${in}" } }
  - { id: b, op: src, inputs: [a], params: { path: "${in}" } }

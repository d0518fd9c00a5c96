# expect: 4:59: parameter 'budget' of op 'cache' must be a byte size such as 4096 or 64MiB, got 'lots'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: c, op: cache, inputs: [read], params: { budget: lots } }

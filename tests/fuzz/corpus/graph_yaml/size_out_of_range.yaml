# expect: 4:59: parameter 'budget' of op 'cache' must be at least 4.00 KiB, got 1.00 KiB
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: c, op: cache, inputs: [read], params: { budget: 1k } }

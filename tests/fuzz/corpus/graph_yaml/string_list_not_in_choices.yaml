# expect: 4:57: parameter 'tags' of op 'cache' must be one of its choices, got 'd' (choices: a, b, c)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: c, op: cache, inputs: [read], params: { tags: [a, d] } }

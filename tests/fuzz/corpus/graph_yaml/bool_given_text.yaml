# expect: 4:60: parameter 'verbose' of op 'cache' must be a boolean (true or false), got 'yes'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: c, op: cache, inputs: [read], params: { verbose: yes } }

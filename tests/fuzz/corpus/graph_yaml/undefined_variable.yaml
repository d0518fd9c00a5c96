# expect: 4:60: node 'write': parameter 'path' of op 'sink': undefined variable 'out' (defined: in); pass it with --var out=VALUE
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: write, op: sink, inputs: [read], params: { path: "${out}" } }

# expect: 2:21: settings: memory must be a byte size such as 1GiB or 512MiB, got '1 GiG'
settings: { memory: 1 GiG }
nodes:
  - { id: read, op: src, params: { path: "${in}" } }

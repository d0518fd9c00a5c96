# expect: 2:22: settings: threads must be an integer between 1 and 2147483647, got '0'
settings: { threads: 0 }
nodes:
  - { id: read, op: src, params: { path: "${in}" } }

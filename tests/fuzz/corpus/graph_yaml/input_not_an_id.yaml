# expect: 4:34: node 'h': an input must be a node id (or id.port), got a map
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: h, op: half, inputs: [ { read: 1 } ] }

# expect: 4:11: node 'read': duplicate id 'read' (already used by node #1 at line 3)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: read, op: src, params: { path: "${in}" } }

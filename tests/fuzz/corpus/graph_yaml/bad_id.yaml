# expect: 3:11: node #1: bad id '2read' (ids are letters, digits, '_' and '-', starting with a letter or '_')
nodes:
  - { id: 2read, op: src, params: { path: "${in}" } }

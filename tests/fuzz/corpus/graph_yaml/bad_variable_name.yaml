# expect: 3:42: node 'read': parameter 'path' of op 'src': bad variable name 'in put' in '${in put}'
nodes:
  - { id: read, op: src, params: { path: "${in put}" } }

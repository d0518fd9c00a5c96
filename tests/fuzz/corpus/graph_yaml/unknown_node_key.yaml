# expect: 3:47: node 'read': unknown key 'param' (did you mean 'params'? valid keys: id, op, inputs, params, checkpoint)
nodes:
  - { id: read, op: src, params: { path: x }, param: {} }

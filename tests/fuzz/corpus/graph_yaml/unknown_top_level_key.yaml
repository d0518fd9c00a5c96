# expect: 2:1: unknown top-level key 'setting' (did you mean 'settings'? valid keys: variables, settings, nodes)
setting: { memory: 1GiB }
nodes:
  - { id: read, op: src, params: { path: "${in}" } }

# expect: 2:27: settings: unknown key 'thread' (did you mean 'threads'? valid keys: memory, threads, work, tile_rows, tile_bytes)
settings: { memory: 1GiB, thread: 2 }
nodes:
  - { id: read, op: src, params: { path: "${in}" } }

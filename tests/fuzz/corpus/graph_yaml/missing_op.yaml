# expect: 3:5: node 'read': missing 'op' (known ops: affine, cache, capped, edger, half, merge, mesher, sink, src)
nodes:
  - id: read
    params: { path: "${in}" }

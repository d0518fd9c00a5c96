# expect: 4:21: unknown op 'halve' (did you mean 'half'? known: affine, cache, capped, edger, half, merge, mesher, sink, src)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: half, op: halve, inputs: [read] }

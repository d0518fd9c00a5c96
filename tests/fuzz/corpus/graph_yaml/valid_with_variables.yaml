# every parameter type, settings with variables, ports and a default variable
variables: { in: default.pfm, k: "2", mem: 64MiB }
settings: { memory: "${mem}", threads: 2, work: "/tmp/w$$", tile_rows: 7, tile_bytes: 4096 }
nodes:
  - { id: read, op: src, params: { path: "${in}", pattern: noise } }
  - { id: half, op: half, inputs: [read], params: { step: "${k}" } }
  - { id: move, op: affine, inputs: half, params: { matrix: [1, -2.5, 3e2, "+4"], scale: 2 } }
  - id: keep
    op: cache
    inputs: move
    checkpoint: true
    params:
      budget: 8MiB
      verbose: True
      tags: [a, c]
  - { id: split, op: edger, inputs: keep }
  - { id: join, op: merge, inputs: [split, split.out] }
  - { id: write, op: sink, inputs: join, params: { path: out.pfm } }

# expect: 4:53: node 'half': unknown parameter 'stpe' for op 'half' (did you mean 'step'? known: step)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: half, op: half, inputs: [read], params: { stpe: 2 } }

# expect: 4:60: node 'cap': op 'capped' rejects parameter 'step': must be at most 100 here
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: cap, op: capped, inputs: [read], params: { step: 200 } }

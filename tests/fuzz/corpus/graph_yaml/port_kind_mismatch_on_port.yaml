# expect: 5:36: node 'half': input 'in' of op 'half' takes 'tile', but port 'edges' of node 'edge' (edger) sends 'mesh'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: edge, op: edger, inputs: [read] }
  - { id: half, op: half, inputs: [edge.edges] }

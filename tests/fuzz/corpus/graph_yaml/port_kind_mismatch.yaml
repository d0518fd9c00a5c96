# expect: 4:38: node 'mesh': input 'in' of op 'mesher' takes 'mesh', but node 'read' (src) sends 'tile'
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: mesh, op: mesher, inputs: [read] }

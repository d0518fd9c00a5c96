# expect: 5:38: node 'mesh': input 'edge.' names no port after the '.' (write the node id alone for its first output, or id.port)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: edge, op: edger, inputs: [read] }
  - { id: mesh, op: mesher, inputs: [edge.] }

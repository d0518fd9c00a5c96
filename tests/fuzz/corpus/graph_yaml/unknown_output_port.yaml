# expect: 4:38: node 'mesh': input 'in' takes port 'edgs' of node 'edge' (edger), which has no such output (did you mean 'edges'? its outputs: out, edges)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: mesh, op: mesher, inputs: [edge.edgs] }
  - { id: edge, op: edger, inputs: [read] }

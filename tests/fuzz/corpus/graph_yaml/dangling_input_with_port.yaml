# expect: 4:38: node 'mesh': dangling input 'egde': no node has that id (did you mean 'edge'? nodes: read, mesh, edge)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: mesh, op: mesher, inputs: [egde.edges] }
  - { id: edge, op: edger, inputs: [read] }

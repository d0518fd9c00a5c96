# expect: 4:36: node 'half': dangling input 'raed': no node has that id (did you mean 'read'? nodes: read, half)
nodes:
  - { id: read, op: src, params: { path: "${in}" } }
  - { id: half, op: half, inputs: [raed] }

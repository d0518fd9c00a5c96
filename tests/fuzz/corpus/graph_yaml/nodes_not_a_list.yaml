# expect: 3:3: 'nodes' must be a list of nodes, got a map
nodes:
  read: { op: src }

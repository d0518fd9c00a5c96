# expect: 2:8: 'nodes' is empty: a graph needs at least one node
nodes: []

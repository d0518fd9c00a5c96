# expect: 2:1: missing 'nodes' (a graph needs a list of nodes)
settings: { memory: 1GiB }

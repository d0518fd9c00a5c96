# expect: 2:1: a graph must be a map with keys: variables, settings, nodes
- { id: read, op: src }

# expect: 2:1: a graph must be a map with keys: settings, nodes
- { id: read, op: src }

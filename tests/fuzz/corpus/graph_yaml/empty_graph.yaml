# expect: 1:1: empty graph: expected a map with 'nodes:'

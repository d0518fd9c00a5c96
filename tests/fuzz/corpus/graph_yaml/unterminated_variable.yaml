# expect: 3:42: unterminated variable reference in '${in.pfm' (write ${NAME}, or $$ for a literal $)
nodes:
  - { id: read, op: src, params: { path: "${in.pfm" } }

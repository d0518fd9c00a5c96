# expect: 3:60: parameter 'pattern' of op 'src' must be one of its choices, got 'nosie' (did you mean 'noise'? choices: ramp, noise)
nodes:
  - { id: read, op: src, params: { path: "${in}", pattern: nosie } }

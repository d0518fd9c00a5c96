# barrier.yaml — gather a whole scan before passing it on: the shape of every gather-then-emit
# stage, and the way to watch the engine spill. With --memory below the scan's size the barrier's
# hold buffer goes to disk (zstd, checksummed) and comes back in order; the output is the same
# bytes as with a roomy budget.
#
#   read ──► hold ──► write
#
#   rangeflow run graphs/barrier.yaml --var in=scan.pfm --var out=copy.pfm --memory 200MiB
settings: { memory: 1GiB }
nodes:
  - { id: read,  op: read_pfm,  params: { path: "${in}" } }
  - { id: hold,  op: barrier,   inputs: [read] }
  - { id: write, op: write_pfm, inputs: [hold], params: { path: "${out}" } }

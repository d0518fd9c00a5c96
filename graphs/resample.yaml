# resample.yaml — halve a scan's resolution (seed §3.2: "subsample by 2").
#
#   read ──► half ──► write
#
#   rangeflow run graphs/resample.yaml --var in=scan.pfm --var out=half.pfm
#
# The output's sidecar (half.pfm.json) carries the scan's name, scanner position and transform.
settings: { memory: 1GiB }
nodes:
  - { id: read,  op: read_pfm,  params: { path: "${in}" } }
  - { id: half,  op: subsample, inputs: [read], params: { step: 2 } }
  - { id: write, op: write_pfm, inputs: [half], params: { path: "${out}" } }

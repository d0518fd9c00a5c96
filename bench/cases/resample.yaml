# bench case: resample — read, subsample by 2, write. Synth: 18000x3200 (the seed's scanner).
# bench/bench.sh bench/cases/resample.yaml --threads 2 --memory 1GiB --cap 1G
nodes:
  - { id: read,  op: read_pfm,  params: { path: "${in}" } }
  - { id: half,  op: subsample, inputs: [read], params: { step: 2 } }
  - { id: write, op: write_pfm, inputs: [half], params: { path: "${out}" } }

# preprocess.yaml — the seed's pre-processing (§3.2, §4.1): the edge-preserving Gaussian applied
# five times, then subsample by 2 (a quarter of the points, no visible loss after filtering).
#
#   read ──► smooth (filter ×5) ──► half (subsample 2) ──► write
#
#   rangeflow run graphs/preprocess.yaml --var in=scan.pfm --var out=pre.pfm
#
# threshold: 5 cm keeps 10 cm steps (column bases, stair risers) sharp while averaging the
# scanner's 0.5–3 cm range noise. Tiles carry 5 halo rows (one per pass), so the streamed result
# equals filtering the whole image at once.
settings: { memory: 1GiB }
nodes:
  - { id: read,   op: read_pfm,  params: { path: "${in}" } }
  - { id: smooth, op: filter,    inputs: [read], params: { threshold: 0.05, passes: 5 } }
  - { id: half,   op: subsample, inputs: [smooth], params: { step: 2 } }
  - { id: write,  op: write_pfm, inputs: [half], params: { path: "${out}" } }

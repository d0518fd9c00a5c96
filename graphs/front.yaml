# front.yaml — the seed's per-scan half of the pipeline (§3.2–3.4, §4.1, §4.3): from range images
# to one triangulated mesh per (scan, big voxel).
#
#   read ─► smooth (filter ×5) ─► half (subsample 2) ─► register (transform) ─► frame (adjust_frame)
#        ─► bin (bin_to_voxel) ─► mesh (triangulate) ─► ply (write_ply)
#
#   rangeflow run graphs/front.yaml --var scans='scans/*.pfm' --var out=voxels/
#
# Output: ${out}/<scan>_voxel_<x>_<y>_<z>.ply for every non-empty (scan, voxel), and
# ${out}/manifest.json listing them.
#
# Thresholds (seed table 4.2): at full resolution triangulate with max_edge 0.03 m and
# max_edge_ratio 0.0002; after subsampling by 2 (as here) double both: 0.06 m and 0.0004.
# To run at full resolution, remove the `half` node (and feed `register` from `smooth`) and
# set the first pair.
#
# Registration: `register` applies the identity here; give it `aln: scans.aln` (MeshAlign) or
# `translations: prealign.txt` to move each scan by its own matrix.
#
# Frame and grid: the built-in synthetic temple (`rangeflow synth`) spans x -18..18, y -9..9,
# z 0..9.5 m; the anchor moves its min corner (with a margin) to the origin, so the grid of
# 9 × 5 × 3 voxels of 4.2 m (the seed's voxel size) holds all of it with positive coordinates.
# Points outside the grid (the surrounding terrain) are counted and dropped: nothing takes bin's
# `outside` port here (graphs/terrain.yaml does).
# For a grid from the data's extent instead (the seed's dynamic grid), run graphs/extent.yaml
# first and pass --var grid=grid.json; the default, empty, keeps the static grid above.
#
# Reruns: `bin` is a checkpoint node, so after a change to `mesh` or `ply` a rerun replays the
# shards kept in the work directory instead of reading and filtering the scans again.
variables: { grid: "" }
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_pfm,     params: { path: "${scans}" } }
  - { id: smooth,   op: filter,       inputs: [read],     params: { threshold: 0.05, passes: 5 } }
  - { id: half,     op: subsample,    inputs: [smooth],   params: { step: 2 } }
  - { id: register, op: transform,    inputs: [half] }
  - { id: frame,    op: adjust_frame, inputs: [register], params: { anchor: [-18.9, -10.5, -0.5] } }
  - { id: bin,      op: bin_to_voxel, inputs: [frame], checkpoint: true,
      params: { origin: [0, 0, 0], size: 4.2, counts: [9, 5, 3], overlap: 0.05, grid_file: "${grid}" } }
  - { id: mesh,     op: triangulate,  inputs: [bin],      params: { max_edge: 0.06, max_edge_ratio: 0.0004 } }
  - { id: ply,      op: write_ply,    inputs: [mesh],     params: { dir: "${out}" } }

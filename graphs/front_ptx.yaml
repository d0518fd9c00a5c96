# front_ptx.yaml — front.yaml for Leica PTX scans, keeping each point's return intensity: the
# mesh vertices' confidence comes from it, and write_ply stores it per vertex.
#
#   read (read_ptx) ─► smooth ─► half ─► register ─► frame ─► bin ─► mesh ─► ply
#
#   rangeflow run graphs/front_ptx.yaml --var scans='scans/*.ptx' --var out=voxels/
#
# Output: as front.yaml, with a `float confidence` per vertex in every PLY file.
#
# Intensity: read_ptx maps it from `intensity_range` (Cyclone writes 0..1; other exporters use
# e.g. -2048..2047: edit the read node) onto 0..1. It belongs
# to the measurement, so filter, subsample, transform and adjust_frame keep it; a pixel the
# filter fills gets 0. `--var confidence=` picks what a vertex's confidence is: angle_intensity
# (default: the cosine of the viewing angle times the intensity), intensity, or angle (as
# front.yaml). PTX frames: read_ptx applies each scan's header matrix, so `register` is the
# identity here; read with apply_transform: false to register with an .aln file instead.
# Frame, grid and thresholds: as in front.yaml.
variables: { grid: "", confidence: angle_intensity }
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_ptx,     params: { path: "${scans}", intensity: true, intensity_range: [0, 1] } }
  - { id: smooth,   op: filter,       inputs: [read],     params: { threshold: 0.05, passes: 5 } }
  - { id: half,     op: subsample,    inputs: [smooth],   params: { step: 2 } }
  - { id: register, op: transform,    inputs: [half] }
  - { id: frame,    op: adjust_frame, inputs: [register], params: { anchor: [-18.9, -10.5, -0.5] } }
  - { id: bin,      op: bin_to_voxel, inputs: [frame], checkpoint: true,
      params: { origin: [0, 0, 0], size: 4.2, counts: [9, 5, 3], overlap: 0.05, grid_file: "${grid}" } }
  - { id: mesh,     op: triangulate,  inputs: [bin],
      params: { max_edge: 0.06, max_edge_ratio: 0.0004, confidence: "${confidence}" } }
  - { id: ply,      op: write_ply,    inputs: [mesh],     params: { dir: "${out}", confidence: true } }

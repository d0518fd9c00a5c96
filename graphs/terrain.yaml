# terrain.yaml — front.yaml that also keeps the surrounding terrain (seed §4.7): the returns that
# fall in no big voxel leave bin_to_voxel on its `outside` port and become one mesh per scan.
#
#   read ─► smooth (filter ×5) ─► half (subsample 2) ─► register ─► frame ─► bin (bin_to_voxel)
#     bin.out     ─► mesh (triangulate)   ─► ply (write_ply)          ${out}/voxels/
#     bin.outside ─► ground (triangulate) ─► ground_ply (write_ply)   ${out}/terrain/
#
#   rangeflow run graphs/terrain.yaml --var scans='scans/*.pfm' --var out=model/
#
# Output: ${out}/voxels/<scan>_voxel_<x>_<y>_<z>.ply (the same files, byte for byte, as
# front.yaml writes) and ${out}/terrain/<scan>_outside.ply, each folder with its manifest.json.
# A node takes a port other than the first with `inputs: [node.port]`; `rangeflow ops
# bin_to_voxel` lists its ports.
#
# The seed separates the terrain with "an inverse function keeping only the data not belonging to
# the Parthenon structure", subsamples it once more and merges it in one piece with a coarser
# fine grid. Here it is triangulated per scan in the image plane, at the same resolution and
# thresholds as the structure (seed table 4.2, after subsampling by 2): merge works in big
# voxels, and the outside has none. Frame, grid and thresholds: as in front.yaml.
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
  - { id: ply,      op: write_ply,    inputs: [mesh],     params: { dir: "${out}/voxels" } }
  - { id: ground,   op: triangulate,  inputs: [bin.outside], params: { max_edge: 0.06, max_edge_ratio: 0.0004 } }
  - { id: ground_ply, op: write_ply,  inputs: [ground],   params: { dir: "${out}/terrain" } }

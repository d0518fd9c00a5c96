# mesh_full.yaml — one scan meshed at full resolution, per big voxel, as fast as the machine goes:
# no filtering and no subsampling, the seed's full-resolution thresholds (table 4.2).
#
#   read ─► bin (bin_to_voxel) ─► mesh (triangulate) ─► ply (write_ply)
#
#   rangeflow run graphs/mesh_full.yaml --var scans=scan.pfm --var out=full/
#
# Output: ${out}/<scan>_voxel_<x>_<y>_<z>.ply for every non-empty (scan, voxel), and
# ${out}/manifest.json listing them. About 60 bytes of PLY per return: plan for ~2 GB per
# 18000 × 3200 scan.
#
# Grid: 19 × 19 × 3 voxels of 4.2 m from (-60, -52, -0.3), everything the synthetic scanner at
# its default position (-20, -12, 1.7) sees within its 40 m range (the temple and the terrain
# around it), in the scan's own frame. For other scans, measure the extent first
# (graphs/extent.yaml) and pass it with --var grid=grid.json.
#
# Thresholds: max_edge 0.03 m and max_edge_ratio 0.0002 are the seed's values at full resolution
# (front.yaml, after subsampling by 2, doubles both).
variables: { grid: "" }
settings: { memory: 1GiB }
nodes:
  - { id: read, op: read_pfm,     params: { path: "${scans}" } }
  - { id: bin,  op: bin_to_voxel, inputs: [read],
      params: { origin: [-60, -52, -0.3], size: 4.2, counts: [19, 19, 3], overlap: 0.05, grid_file: "${grid}" } }
  - { id: mesh, op: triangulate,  inputs: [bin],  params: { max_edge: 0.03, max_edge_ratio: 0.0002 } }
  - { id: ply,  op: write_ply,    inputs: [mesh], params: { dir: "${out}" } }

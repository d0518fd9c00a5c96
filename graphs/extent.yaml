# extent.yaml — the first pass of the seed's dynamic voxel grid (§4.3.2, its first variant): the
# extent of every return of every scan, after the same steps front.yaml and parthenon.yaml take
# before binning, written as a grid file. The second pass reads it with bin_to_voxel's grid_file:
#
#   rangeflow run graphs/extent.yaml --var 'scans=scans/*.pfm' --var grid=grid.json
#   rangeflow run graphs/front.yaml  --var 'scans=scans/*.pfm' --var out=voxels/ --var grid=grid.json
#
# `extent` reduces each scan's tiles as they stream by to one small extent; only those are
# gathered, so `grid` waits for one tiny chunk per scan, not for every tile of every scan. Its
# checkpoint (a few hundred bytes per scan) lets a rerun with other `counts`, `size` or `margin`,
# or after the grid file was lost, write the grid again without reading the scans.
# `counts` is the most voxels per axis (cubes: the longest axis decides the size); or set `size`.
# It reads every pixel, unfiltered and not subsampled: filtering averages neighbours, so it never
# moves a point outside the raw pixels' extent, and neither does keeping fewer of them.
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_pfm,       params: { path: "${scans}" } }
  - { id: register, op: transform,      inputs: [read] }
  - { id: frame,    op: adjust_frame,   inputs: [register], params: { anchor: [-18.9, -10.5, -0.5] } }
  - { id: extent,   op: measure_extent, inputs: [frame],    checkpoint: true }
  - { id: grid,     op: write_grid,     inputs: [extent],   params: { file: "${grid}", counts: [9, 5, 3] } }

# parthenon_site.yaml — parthenon.yaml plus the surrounding terrain at low resolution (seed §1,
# "its surrounding terrain (200m×200m) at low resolution"; §4.7): the structure, node for node
# and byte for byte as parthenon.yaml makes it, and the terrain merged on a 5 cm lattice in
# 20 m voxels, cleaned and decimated the same way, with no terrain surface inside the
# structure's grid box. Each scan is read once: the branches part after `frame`.
#
#   read ─► smooth ─► half ─► register ─► frame ─┬► bin ─► merge ─► clean ─► holes ─► levels ─► voxels, stitch ×4
#                                               │   (the structure: parthenon.yaml's nodes)
#                                               └► terrain_crop (crop_box: the grid box's inside dropped)
#                                                  ─► terrain_bin (20 m voxels) ─► terrain_merge (5 cm)
#                                                  ─► terrain_clean ─► terrain_levels ─┬► terrain_voxels (write_ply)
#                                                                                     └► terrain_stitch, terrain_5pct (stitch)
#
#   rangeflow run graphs/parthenon_site.yaml --var scans='scans/*.pfm' --var out=site/
#
# Output: everything parthenon.yaml writes (${out}/voxels/, merged.ply, merged_20pct.ply,
# merged_10pct.ply, merged_5pct.ply: the same bytes), and the terrain:
# ${out}/terrain/<level>/voxel_<x>_<y>_<z>.ply for levels full, 20pct, 10pct, 5pct (voxel names
# of the terrain grid), ${out}/terrain/manifest.json, and the welded terrain ${out}/terrain.ply
# (full) and ${out}/terrain_5pct.ply.
#
# The terrain grid: 10 × 10 × 2 voxels of 20 m from (-81.1, -89.5, -10): 200 × 200 m centred on
# the structure's grid box (its centre is (18.9, 10.5)), z from -10 to 30 m (the synthetic
# ground lies at z = 0.5). Returns beyond it are dropped (counted as terrain_bin's
# outside_points). The seed subsamples the terrain once more (§4.7); here that lost most of the
# ground 30–40 m from a scanner (measured on one 18000 × 3200 scan: 118 instead of 1216 m² of
# that ring), so the terrain takes `frame`'s points as the structure does.
#
# Lattice and band: resolution 5 cm, truncation 1 m. A line of sight meets open ground at a
# grazing angle (2.4° at 40 m from a scanner 1.7 m up), and merge updates the samples along it
# within ±truncation of the point, so the band is truncation × sin(angle) high: at 3 × the
# lattice (15 cm) it spans two sample layers only within about 10 m of the scanner, and the
# ground beyond had no surface (248 m² in all from that scan; 0.5 m: 1425 m², up to 30 m away;
# 1 m: 3328 m², up to 40 m). min_weight 0.1: a point 32 m away weighs (10/32)² = 0.1 (weighting:
# range), and far samples are seen by a few points only (min_weight 0.5 left the ring 30–40 m
# away bare: 6 instead of 1216 m²). The
# ground's vertices lie 0.5 mm from it on average (p95 1.2 mm). normal_reach 1 m: after one
# subsampling, rows of open ground lie 0.77 m apart at 40 m, and a point without a neighbour
# within normal_reach has no normal and is left out of the merge. Overlap 1.1 m: merge needs
# truncation + 1.87 × resolution = 1.093 m.
#
# No terrain inside the structure's grid box [0, 0, 0]..[37.8, 21, 12.6] (9 × 5 × 3 voxels of
# 4.2 m), exactly: terrain_merge's exclude_min/exclude_max skip the lattice cubes inside that box,
# whose faces are lattice planes (multiples of 5 cm), so the terrain ends on its faces, where the
# structure's meshes end too (no vertex is inside by more than a float's rounding of the face's
# coordinate, under 1 µm; decimate keeps border vertices where they are). terrain_crop drops the
# returns of that box shrunk by 2.2 m, [2.2, 2.2, 2.2]..[35.6, 18.8, 10.4]: the structure's
# points (1.10 M of 8.17 M returns of one full scan) never enter the terrain branch, yet every
# point that reaches a sample around the faces (within truncation + 0.87 × resolution = 1.04 m)
# keeps its normal's neighbours (within normal_reach, 1 m), so the terrain is byte for byte
# what an uncropped merge makes (tested). Without that margin the terrain near the faces
# changes, though little: 114.8 instead of 115.3 m² within 2 m of them on one full scan. With
# other voxel_size / nx / ny / nz both boxes must follow (numbers here, not variables).
#
# clean drops terrain pieces of fewer than ${terrain_min_triangles} triangles (100 by default:
# about 25 cm across at 5 cm; the fragments of far, sparsely seen ground); pass
# --var terrain_min_triangles=0 to keep them. No fill_holes: on the sparse far ground its patches
# made the decimated terrain 4 × larger (4.36 M instead of 1.03 M faces at level full). decimate:
# full_error 12.5 mm (a quarter of the lattice, as parthenon.yaml's 3 mm of 1.2 cm) and
# max_error 40 mm; the levels stop short of their shares where their error would pass it (the
# manifest lists every file's error).
#
# Reruns: `bin`, `merge`, `terrain_bin` and `terrain_merge` are checkpoint nodes, so a change
# in one branch redoes that branch from its nearest checkpoint only.
variables: { voxels: all, voxel_size: 4.2, nx: 9, ny: 5, nz: 3, min_triangles: 100, terrain_min_triangles: 100 }
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_pfm,     params: { path: "${scans}" } }
  - { id: smooth,   op: filter,       inputs: [read],     params: { threshold: 0.05, passes: 5 } }
  - { id: half,     op: subsample,    inputs: [smooth],   params: { step: 2 } }
  - { id: register, op: transform,    inputs: [half] }
  - { id: frame,    op: adjust_frame, inputs: [register], params: { anchor: [-18.9, -10.5, -0.5] } }
  - { id: bin,      op: bin_to_voxel, inputs: [frame], checkpoint: true,
      params: { origin: [0, 0, 0], size: "${voxel_size}", counts: ["${nx}", "${ny}", "${nz}"], overlap: 0.1 } }
  - { id: merge,    op: merge,        inputs: [bin], checkpoint: true,
      params: { resolution: 0.012, truncation: 0.04, min_weight: 1.0, weighting: range, distance: point_to_plane,
                voxels: "${voxels}" } }
  - { id: clean,    op: clean,        inputs: [merge],    params: { min_triangles: "${min_triangles}" } }
  - { id: holes,    op: fill_holes,   inputs: [clean],    params: { max_edges: 200, max_diameter: 0.5 } }
  - { id: levels,   op: decimate,     inputs: [holes],    params: { levels: [0.2, 0.1, 0.05], max_error: 0.05 } }
  - { id: voxels,   op: write_ply,    inputs: [levels],   params: { dir: "${out}/voxels" } }
  - { id: stitch,   op: stitch,       inputs: [levels],   params: { file: "${out}/merged.ply", level: full } }
  - { id: stitch_20pct, op: stitch,   inputs: [levels],   params: { file: "${out}/merged_20pct.ply", level: 20pct } }
  - { id: stitch_10pct, op: stitch,   inputs: [levels],   params: { file: "${out}/merged_10pct.ply", level: 10pct } }
  - { id: stitch_5pct,  op: stitch,   inputs: [levels],   params: { file: "${out}/merged_5pct.ply", level: 5pct } }
  - { id: terrain_crop,   op: crop_box,     inputs: [frame],
      params: { min: [2.2, 2.2, 2.2], max: [35.6, 18.8, 10.4], keep: outside } }
  - { id: terrain_bin,    op: bin_to_voxel, inputs: [terrain_crop], checkpoint: true,
      params: { origin: [-81.1, -89.5, -10], size: 20, counts: [10, 10, 2], overlap: 1.1, normal_reach: 1.0 } }
  - { id: terrain_merge,  op: merge,        inputs: [terrain_bin], checkpoint: true,
      params: { resolution: 0.05, truncation: 1.0, min_weight: 0.1, weighting: range, distance: point_to_plane,
                exclude_min: [0, 0, 0], exclude_max: [37.8, 21, 12.6] } }
  - { id: terrain_clean,  op: clean,        inputs: [terrain_merge], params: { min_triangles: "${terrain_min_triangles}" } }
  - { id: terrain_levels, op: decimate,     inputs: [terrain_clean],
      params: { levels: [0.2, 0.1, 0.05], full_error: 0.0125, max_error: 0.04 } }
  - { id: terrain_voxels, op: write_ply,    inputs: [terrain_levels], params: { dir: "${out}/terrain" } }
  - { id: terrain_stitch, op: stitch,       inputs: [terrain_levels], params: { file: "${out}/terrain.ply", level: full } }
  - { id: terrain_5pct,   op: stitch,       inputs: [terrain_levels], params: { file: "${out}/terrain_5pct.ply", level: 5pct } }

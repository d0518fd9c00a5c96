# parthenon.yaml — the seed's whole pipeline (§3.2–3.6, §4.1–4.5): from range scans to one merged
# mesh per big voxel, cleaned, its holes filled, decimated into levels of detail, plus the welded
# union of each level as one file.
#
#   read ─► smooth (filter ×5) ─► half (subsample 2) ─► register (transform) ─► frame (adjust_frame)
#        ─► bin (bin_to_voxel) ─► merge (TSDF per voxel, all scans) ─► clean (floating pieces, whole
#           model) ─► holes (fill_holes, whole model) ─► levels (decimate per voxel) ─┬► voxels (write_ply)
#                                                                                └► stitch ×4 (one PLY a level)
#
#   rangeflow run graphs/parthenon.yaml --var scans='scans/*.pfm' --var out=merged/
#
# Output: ${out}/voxels/<level>/voxel_<x>_<y>_<z>.ply for every non-empty big voxel and every level
# (full, 20pct, 10pct, 5pct: the full level is merge's mesh simplified within a quarter of the
# lattice, the others 20, 10 and 5 % of its faces, each stopping short where its error would pass
# 5 cm; the manifest has every file's error), ${out}/voxels/manifest.json listing them (voxel,
# level, bounds, counts, achieved error, scans used), and the welded union of each level:
# ${out}/merged.ply (full), merged_20pct.ply, merged_10pct.ply, merged_5pct.ply. Every voxel's
# seams are locked in every level, so any mix of levels across voxels welds without cracks.
#
# clean drops connected components of fewer than ${min_triangles} triangles (100 by default:
# about 6 cm across at 1.2 cm), joined across voxel faces, so a piece is judged whole; scans much
# coarser than the lattice merge into small pieces only: pass --var min_triangles=0 to keep them.
# fill_holes fills holes of at most 200 edges and 0.5 m, also those across voxel faces (joined
# from the voxels they reach, each patch in one voxel, welded in by shared keys).
#
# Merging waits until every scan has been binned (a voxel needs all scans), so the binned points
# of all scans go to the work directory's spill files first: plan for about 20 bytes per point,
# zstd-compressed, of free disk under --work.
#
# Seams: merge checks that bin_to_voxel's overlap covers what its cubes read (truncation +
# 1.87 × resolution = 6.3 cm here); 0.1 m leaves room. Each voxel emits only the fine cells it
# owns, so the voxel files hold each surface piece once and `stitch` only welds shared vertices.
#
# Frame and grid as in front.yaml: the synthetic temple (x -18..18, y -9..9, z 0..9.5 m) moved to
# positive coordinates, 9 × 5 × 3 voxels of 4.2 m. To re-merge some voxels alone (the same bytes
# as in the full run), pass --var voxels=voxel_4_2_0,voxel_5_2_0.
#
# Reruns: `bin` and `merge` are checkpoint nodes. A rerun after a touched scan reads and bins
# that scan alone, merges the voxels it feeds and replays every other voxel from merge's
# checkpoints into clean; after a merge parameter change it replays bin's shards instead of
# reading the scans; after a clean, fill_holes or decimate change it replays merge's voxels. A
# rerun with nothing changed does nothing: it reads no scan and no checkpoint.
#
# The grid: --var voxel_size=1 --var nx=38 --var ny=21 --var nz=13 covers the same box with
# 10,374 voxels of 1 m (bench/scale-bench.sh).
# Registration: `register` applies --var aln=FILE, a MeshAlign .aln (graphs/register.yaml writes
# one: reg/scans.aln); the default, empty, leaves the scans where they are.
variables: { voxels: all, voxel_size: 4.2, nx: 9, ny: 5, nz: 3, min_triangles: 100, aln: "" }
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_pfm,     params: { path: "${scans}" } }
  - { id: smooth,   op: filter,       inputs: [read],     params: { threshold: 0.05, passes: 5 } }
  - { id: half,     op: subsample,    inputs: [smooth],   params: { step: 2 } }
  - { id: register, op: transform,    inputs: [half],     params: { aln: "${aln}" } }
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

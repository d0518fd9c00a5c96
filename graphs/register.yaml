# register.yaml — registration (seed §3.3): align every scan to the others and write a MeshAlign
# .aln that parthenon.yaml (or front.yaml) applies with its `register` node.
#
#   read ─► smooth (filter ×5) ─► half (subsample 2) ─► samples (sample_points) ─► register
#
#   rangeflow run graphs/register.yaml --var scans='scans/*.pfm' --var out=reg/
#   rangeflow run graphs/parthenon.yaml --var scans='scans/*.pfm' --var out=merged/ \
#       --var aln=reg/scans.aln
#
# Output: ${out}/scans.aln (per scan, mesh line <scan name>.ply, its motion from the frame the
# scans are read in to the identity scan's, the centre of the graph of aligned pairs) and
# ${out}/registration.json (pairs, overlaps, RMS before and after ICP, inlier fractions,
# iterations, which pairs the global solve kept and the weight it gave each, the identity scan;
# with initial=level, each
# pair's free-space violation: a pair whose pose puts surfaces where the other scan saw through
# is refused, status free_space_conflict).
#
# The filter and subsampling are parthenon.yaml's, so the samples are points of the surfaces it
# merges. `samples` keeps at most ${max_points} oriented points per scan (normal-space sampling
# on the grid normals, within 40 m of the scanner), so registration's memory does not grow with
# the scans' resolution.
#
# Initial estimates: --var initial=given (the default) when the scans are roughly aligned already
# (pre-aligned on site, sidecar transforms): pairs that share ${min_overlap} of their coarse
# cells are aligned from where they are, each scan's ${max_partners} (6) largest overlaps and a
# tree of the largest that joins every scan (0: every overlapping pair, n(n-1)/2 ICPs for scans
# that all see one building). --var initial=level when they are not (each in its own
# scanner's frame) but the scanner stood level: each pair is searched over yaw and offsets up to
# 15 m first. Which pairs: each scan with the level_partners (4) before and after it in name order
# (numbers by value: s2 before s10, s100 after s99; around: the last and the first are
# neighbours), so name the scans in the order they were taken; 0 pairs every scan with every other, n(n-1)/2 searches. Scans whose overlapping pairs do
# not join up fail the run, naming the groups. Loop closures (level, close_loops): once the
# searched pairs join every scan, the pairs that overlap under the solved poses but were not
# kept, or were not tried, are aligned again by ICP from those poses (the max_partners largest
# overlaps of each scan) and the graph is solved
# again with them (start "poses" in registration.json); --var close_loops=false leaves them out.
#
# Reruns: `samples` is a checkpoint node, so a rerun after a change to `register` (min_overlap,
# initial) reads no scan; a rerun with nothing changed reads nothing.
# Normals: neighbours within normal_reach of a point are surface (farther ones a depth edge).
# 0.3 m suits scans down to 1800 columns after subsampling, whose pixels are 14 cm apart at 40 m;
# at the seed's 18000 columns, 0.1 m (bin_to_voxel's) keeps depth edges sharper.
# Dense targets: a pair aligns the source's samples to a dense target of the other scan, one
# return per ${target_spacing} cell (coarser when more than ${max_target_points} cells), so a
# sample finds the surface it lies on at any resolution; register loads one target at a time.
# The target's spacing sets most of a pair's error at the seed's size: 1,200,000 keeps the 5 cm
# cells of a full-size scan of a ruined site (825,000 of them), where 300,000 left 20 cm cells
# and pairs 2-3 times as far off.
# --var max_target_points=0 aligns samples to samples.
variables: { initial: given, min_overlap: 0.3, max_points: 50000, normal_reach: 0.3,
             target_spacing: 0.05, max_target_points: 1200000, level_partners: 4,
             close_loops: true, max_partners: 6 }
settings: { memory: 1GiB }
nodes:
  - { id: read,     op: read_pfm,      params: { path: "${scans}" } }
  - { id: smooth,   op: filter,        inputs: [read],    params: { threshold: 0.05, passes: 5 } }
  - { id: half,     op: subsample,     inputs: [smooth],  params: { step: 2 } }
  - { id: samples,  op: sample_points, inputs: [half], checkpoint: true,
      params: { max_points: "${max_points}", max_range: 40, normal_reach: "${normal_reach}",
                target_spacing: "${target_spacing}", max_target_points: "${max_target_points}" } }
  - { id: register, op: register,      inputs: [samples],
      params: { aln: "${out}/scans.aln", report: "${out}/registration.json", initial: "${initial}",
                min_overlap: "${min_overlap}", level_partners: "${level_partners}",
                close_loops: "${close_loops}", max_partners: "${max_partners}" } }

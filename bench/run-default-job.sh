#!/usr/bin/env bash
# The main job on a generated default scan: installs what is missing, builds the release preset,
# synthesizes one 18000x3200 panoramic scan (the seed's scanner: 58M points, 660 MiB), and runs
# the whole pipeline, graphs/parthenon.yaml (filter, subsample, register, frame, bin to 4.2 m
# voxels, merge each voxel on the 1.2 cm lattice, clean, fill holes, decimate into levels, stitch
# each level), with 2 threads inside a 1 GiB budget,
# printing the per-stage table. Four scans: bench/merge-bench.sh.
# Output and work files go to ${RANGEFLOW_DEMO_DIR:-rangeflow-demo}.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir=${RANGEFLOW_DEMO_DIR:-rangeflow-demo}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
cd "$root"
bash .ci/install-deps
cmake --preset release >/dev/null
cmake --build --preset release --target rangeflow
bin="$root/build/release/engine/cli/rangeflow"
[ -f "$dir/scan.pfm" ] || "$bin" synth --out "$dir/scan.pfm"
"$bin" run "$root/graphs/parthenon.yaml" --var scans="$dir/scan.pfm" --var out="$dir/merged" \
  --threads 2 --memory 1GiB --work "$dir/work"
echo "meshes: $dir/merged/voxels/<level>/*.ply (manifest.json), welded: $dir/merged/merged*.ply"
echo "metrics: $dir/work/metrics.json"

#!/usr/bin/env bash
# bench/merge-bench.sh — the whole pipeline (graphs/parthenon.yaml) on four overlapping synthetic
# panoramic scans around the temple, under a hard memory cap, then the merged mesh's accuracy.
#
#   bench/merge-bench.sh [--width W] [--height H] [--threads N] [--memory SIZE] [--cap SIZE]
#                        [--no-accuracy] [-- extra rangeflow run flags]
#
# Defaults: 18000 x 3200 scans (the seed's, 58 M points each), 2 threads, --memory 1GiB under
# ../shared/tools/memcap --limit 1G. Scans are cached in $BENCH_DIR (default /tmp/rangeflow-bench),
# ~660 MiB each; the run's spill files go to $BENCH_DIR/merge-work (about 1.5 GiB at full size).
# Prints rangeflow's per-node table, memcap's peak RSS, and rangeflow-accuracy's figures for the
# merged voxels against noiseless copies of the scans (every 16th reference point inside the
# grid: the surrounding terrain is not merged).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
width=18000; height=3200; threads=2; memory=1GiB; cap=1G; accuracy=1; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --no-accuracy) accuracy=0; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "merge-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build="$root/build/release"
if [ ! -x "$build/engine/cli/rangeflow" ] || [ ! -x "$build/bench/rangeflow-accuracy" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow rangeflow-accuracy >/dev/null)
fi
bin="$build/engine/cli/rangeflow"
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/temple4_${width}x${height}
mkdir -p "$dir/scans" "$dir/truth"
scanners=("-20,-12,1.7" "20,-12,1.7" "20,12,1.7" "-20,12,1.7")
for k in 0 1 2 3; do
  [ -f "$dir/scans/s$k.pfm" ] || "$bin" synth --width "$width" --height "$height" \
      --scanner "${scanners[$k]}" --seed $((k + 1)) --out "$dir/scans/s$k.pfm"
  if [ "$accuracy" = 1 ] && [ ! -f "$dir/truth/t$k.pfm" ]; then
    "$bin" synth --width "$width" --height "$height" --scanner "${scanners[$k]}" \
        --seed $((k + 1)) --noise 0,0 --dropout 0 --out "$dir/truth/t$k.pfm"
  fi
done
out="$dir/merged"; work="$dir/merge-work"
rm -rf "$out" "$work"
cmd=("$bin" run "$root/graphs/parthenon.yaml" --var "scans=$dir/scans/s*.pfm" --var "out=$out"
     --threads "$threads" --memory "$memory" --work "$work" --progress never "${extra[@]}")
echo "== ${cmd[*]}"
"$root/../shared/tools/memcap" --limit "$cap" -- "${cmd[@]}"
du -sh "$out" | sed 's/^/== output: /'
if [ "$accuracy" = 1 ]; then
  # adjust_frame in parthenon.yaml subtracts the anchor (-18.9, -10.5, -0.5).
  "$build/bench/rangeflow-accuracy" --mesh-dir "$out/voxels/full" --reference "$dir"/truth/t*.pfm \
      --translate 18.9,10.5,0.5 --stride 16 --box -18.9,-10.5,-0.5,18.9,10.5,12.1
fi

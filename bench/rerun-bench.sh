#!/usr/bin/env bash
# bench/rerun-bench.sh — what reruns of graphs/parthenon.yaml cost on four synthetic panoramic
# scans around the temple (the scans of bench/merge-bench.sh), each run under a hard memory cap:
#   1. a fresh run (writing bin's and merge's checkpoints),
#   2. the same command again (nothing changed),
#   3. after touching one scan (s1),
#   4. after changing a merge parameter (min_weight 1.0 → 1.5).
#
#   bench/rerun-bench.sh [--width W] [--height H] [--threads N] [--memory SIZE] [--cap SIZE]
#
# Defaults: 18000 x 3200 scans, 2 threads, --memory 1GiB under ../shared/tools/memcap --limit 1G.
# Prints each run's wall time, its reuse line, the merge node's row, and the checkpoints' size.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
width=18000; height=3200; threads=2; memory=1GiB; cap=1G
while [ $# -gt 0 ]; do
  case "$1" in
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "rerun-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build="$root/build/release"
if [ ! -x "$build/engine/cli/rangeflow" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow >/dev/null)
fi
bin="$build/engine/cli/rangeflow"
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/temple4_${width}x${height}
mkdir -p "$dir/scans"
scanners=("-20,-12,1.7" "20,-12,1.7" "20,12,1.7" "-20,12,1.7")
for k in 0 1 2 3; do
  [ -f "$dir/scans/s$k.pfm" ] || "$bin" synth --width "$width" --height "$height" \
      --scanner "${scanners[$k]}" --seed $((k + 1)) --out "$dir/scans/s$k.pfm"
done
out="$dir/rerun-out"; work="$dir/rerun-work"
rm -rf "$out" "$work"
edited="$dir/parthenon-min-weight-1.5.yaml"
sed 's/min_weight: 1.0/min_weight: 1.5/' "$root/graphs/parthenon.yaml" > "$edited"
step() {
  local label=$1 graph=$2
  echo "== $label"
  local cmd=("$bin" run "$graph" --var "scans=$dir/scans/s*.pfm" --var "out=$out"
             --threads "$threads" --memory "$memory" --work "$work" --progress never)
  echo "   ${cmd[*]}"
  local start end
  start=$(date +%s.%N)
  "$root/../shared/tools/memcap" --limit "$cap" -- "${cmd[@]}" |
      grep -E '^rangeflow run:|^merge |^read |^bin |^stitch |^run:' | sed 's/^/   /'
  end=$(date +%s.%N)
  echo "   wall (with process start): $(echo "$end - $start" | bc) s"
}
step "1. fresh run" "$root/graphs/parthenon.yaml"
du -sh "$work/checkpoints/bin" "$work/checkpoints/merge" | sed 's/^/== checkpoints: /'
step "2. same command again" "$root/graphs/parthenon.yaml"
touch "$dir/scans/s1.pfm"
step "3. after touching s1.pfm" "$root/graphs/parthenon.yaml"
step "4. after changing merge's min_weight" "$edited"

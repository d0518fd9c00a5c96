#!/usr/bin/env bash
# bench/parts-bench.sh — the scale benchmark's job run as parts (README, "Running as parts"):
# graphs/parthenon.yaml on the scans bench/scale-bench.sh made, as S scans parts, then V voxels
# parts, each phase P tasks at a time (xargs -P, as a cluster would run an array's tasks), then
# the final part; every task under memcap and /usr/bin/time -v. Run bench/scale-bench.sh with
# the same --scans/--width/--height/--voxel first: it makes the scans and the local run whose
# outputs the parts' outputs are compared with (diff -r).
#
#   bench/parts-bench.sh [--scans N] [--width W] [--height H] [--voxel SIZE] [--scan-parts S]
#                        [--voxel-parts V] [--at-once P] [--threads T] [--memory SIZE]
#                        [--cap SIZE] [-- extra rangeflow run flags]
#
# Defaults: 24 scans of 18000 x 3200, 4.2 m voxels (the seed's 9 x 5 x 3), 4 scans parts, 4 voxels
# parts, 2 at a time, 1 thread and --memory 1GiB per task under memcap --limit 1G ($MEMCAP, default
# ../shared/tools/memcap beside the checkout; $RANGEFLOW_BIN, default the release build). Prints per
# task its wall, CPU seconds and peak RSS; per phase its wall, CPU seconds, cores busy (CPU s /
# wall s) and the largest peak RSS of its tasks; the whole, and whether the outputs match the
# local run's.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
scans=24; width=18000; height=3200; voxel=4.2; scan_parts=4; voxel_parts=4; at_once=2
threads=1; memory=1GiB; cap=1G
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --scans) scans=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --voxel) voxel=$2; shift 2 ;;
    --scan-parts) scan_parts=$2; shift 2 ;;
    --voxel-parts) voxel_parts=$2; shift 2 ;;
    --at-once) at_once=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "parts-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
bin=${RANGEFLOW_BIN:-$root/build/release/engine/cli/rangeflow}
memcap=${MEMCAP:-$root/../shared/tools/memcap}
[ -x "$bin" ] || { echo "parts-bench.sh: no rangeflow at $bin (set RANGEFLOW_BIN)" >&2; exit 2; }
. "$here/ring-scans.sh"
read -r nx ny nz < <(temple_voxels "$voxel")
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/rings_${width}x${height}
in="$dir/in_$scans"
[ -d "$in" ] || { echo "parts-bench.sh: no $in: run bench/scale-bench.sh --scans $scans --width $width --height $height first" >&2; exit 2; }
out="$dir/parts_out"; work="$dir/parts_work"; logs="$dir/parts_logs"
rm -rf "$out" "$work" "$logs"
mkdir -p "$logs"
cmd=("$bin" run "$root/graphs/parthenon.yaml" --var "scans=$in/*.pfm" --var "out=$out"
     --var "voxel_size=$voxel" --var "nx=$nx" --var "ny=$ny" --var "nz=$nz"
     --threads "$threads" --memory "$memory" --work "$work" --progress never -q "${extra[@]}")
echo "== ${cmd[*]} --part ..."
echo "== $scans scans of ${width}x${height}, ${voxel} m voxels, $scan_parts scans parts and" \
     "$voxel_parts voxels parts, $at_once at a time, load $(cut -d' ' -f1-3 /proc/loadavg)"

printf '%q ' "${cmd[@]}" >"$logs/cmd"
# One task: the part under memcap, timed; its figures in $logs/<label>.time.
task() {
  local part=$1 label=${1//[:\/]/-}
  eval "local -a run=($(cat "$logs/cmd"))"
  /usr/bin/time -v -o "$logs/$label.time" "$memcap" --limit "$cap" -- \
      "${run[@]}" --part "$part" >"$logs/$label.log" 2>&1 ||
    { echo "== $part failed: $(tail -3 "$logs/$label.log")" >&2; return 1; }
}
export -f task
export memcap cap logs
figures() {  # label -> "wall cpu rss_kib"
  awk -F': ' '/Elapsed \(wall clock\)/ { n = split($2, t, ":"); w = 0; for (i = 1; i <= n; i++) w = w * 60 + t[i] }
              /User time/ { u = $2 } /System time/ { s = $2 } /Maximum resident/ { r = $2 }
              END { printf "%.1f %.1f %d\n", w, u + s, r }' "$logs/$1.time"
}
phase() {  # name, parts...
  local name=$1; shift
  local start end cpu=0 rss=0 p label w c r
  start=$(date +%s.%N)
  printf '%s\n' "$@" | xargs -P "$at_once" -n 1 bash -c 'task "$1"' _
  end=$(date +%s.%N)
  for p in "$@"; do
    label=${p//[:\/]/-}
    read -r w c r < <(figures "$label")
    echo "== task $p: $w s wall, $c CPU s, peak RSS $((r / 1024)) MiB"
    cpu=$(awk -v a="$cpu" -v b="$c" 'BEGIN { print a + b }')
    [ "$r" -gt "$rss" ] && rss=$r
  done
  awk -v n="$name" -v s="$start" -v e="$end" -v c="$cpu" -v r="$rss" 'BEGIN {
    printf "== phase %s: %.1f s wall, %.1f CPU s, %.2f cores busy, largest task peak RSS %d MiB\n",
           n, e - s, c, c / (e - s), r / 1024 }'
  echo "$end $start $cpu" >>"$logs/phases"
}
scan_list=(); for ((k = 1; k <= scan_parts; k++)); do scan_list+=("scans:$k/$scan_parts"); done
voxel_list=(); for ((k = 1; k <= voxel_parts; k++)); do voxel_list+=("voxels:$k/$voxel_parts"); done
phase scans "${scan_list[@]}"
phase voxels "${voxel_list[@]}"
phase final final
awk '{ w += $1 - $2; c += $3 } END {
  printf "== all parts: %.1f s wall, %.1f CPU s, %.2f cores busy\n", w, c, c / w }' "$logs/phases"
if [ -d "$dir/out" ]; then
  if diff -r "$dir/out" "$out" >/dev/null; then echo "== outputs byte-identical to the local run ($dir/out)"
  else echo "== outputs DIFFER from the local run ($dir/out)"; exit 1; fi
fi

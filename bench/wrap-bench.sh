#!/usr/bin/env bash
# bench/wrap-bench.sh — what the panorama's wrap costs: graphs/front.yaml on one synthetic
# full panorama, with its sidecar's "horizontal_fov_deg": 360 (B, the wrap) and without it
# (B, borders), and, when --base names another build's rangeflow, that build on the scan
# without the field (A), runs alternated so the machine's load falls on all of them alike.
#
#   bench/wrap-bench.sh [--rangeflow BIN] [--base BIN] [--width W] [--height H] [--runs N]
#                       [--cap SIZE] [--dir DIR]
#
# Defaults: BIN = build/release/engine/cli/rangeflow, 6000 × 1066 (a third of the seed's scan
# each way), 3 runs each, 2 threads, --memory 1GiB, under ../shared/tools/memcap --limit SIZE
# (default 1G; $MEMCAP names it elsewhere) and /usr/bin/time -v. Prints one line per run (wall s, user + sys CPU s, cores
# busy = CPU s / wall s, peak RSS MiB), the medians, the load (uptime) before and after, and
# whether A's and B's PLY files without the field are the same bytes (they must be).
# Scans, outputs and work directories go to DIR (default /tmp/rangeflow-bench/wrap).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
rf="$root/build/release/engine/cli/rangeflow"; base=""; width=6000; height=1066; runs=3
cap=1G; dir="${BENCH_DIR:-/tmp/rangeflow-bench}/wrap"
while [ $# -gt 0 ]; do
  case "$1" in
    --rangeflow) rf=$2; shift 2 ;;
    --base) base=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --dir) dir=$2; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "wrap-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
memcap="${MEMCAP:-$root/../shared/tools/memcap}"
[ -x "$memcap" ] || { echo "wrap-bench.sh: $memcap not found" >&2; exit 1; }
mkdir -p "$dir"
"$rf" synth --width "$width" --height "$height" --threads 2 --out "$dir/wrap.pfm" >/dev/null
cp "$dir/wrap.pfm" "$dir/plain.pfm"
# The same sidecar without the field (the line before it loses its comma), named after its file.
awk '{ line[NR] = $0 } END {
       for (i = 1; i <= NR; i++) {
         if (line[i] ~ /"horizontal_fov_deg"/) continue
         if (line[i + 1] ~ /"horizontal_fov_deg"/) sub(/,$/, "", line[i])
         sub(/"name": "wrap"/, "\"name\": \"plain\"", line[i])
         print line[i]
       } }' "$dir/wrap.pfm.json" > "$dir/plain.pfm.json"

declare -A walls cpus
run() {  # label binary scan
  local label=$1 bin=$2 scan=$3 out="$dir/out_$1" log="$dir/time_$1.log"
  rm -rf "$out" "$dir/work_$label"
  "$memcap" --limit "$cap" -- /usr/bin/time -v "$bin" run "$root/graphs/front.yaml" \
      --var "scans=$scan" --var "out=$out" --threads 2 --memory 1GiB \
      --work "$dir/work_$label" -q 2>"$log" >/dev/null
  local wall user sys rss
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/{n=split($2,t,":"); s=0; for(i=1;i<=n;i++) s=s*60+t[i]; print s}' "$log")
  user=$(awk -F': ' '/User time/{print $2}' "$log")
  sys=$(awk -F': ' '/System time/{print $2}' "$log")
  rss=$(awk -F': ' '/Maximum resident/{printf "%.0f", $2/1024}' "$log")
  local cpu; cpu=$(echo "$user + $sys" | bc)
  printf '%-10s wall %7.2f s  cpu %7.2f s  cores %4.2f  peak RSS %4d MiB\n' \
      "$label" "$wall" "$cpu" "$(echo "$cpu / $wall" | bc -l)" "$rss"
  walls[$label]+="$wall "; cpus[$label]+="$cpu "
}
median() { tr ' ' '\n' | sed '/^$/d' | sort -g | awk '{v[NR]=$1} END{print v[int((NR+1)/2)]}'; }

echo "load before: $(uptime)"
for ((k = 1; k <= runs; k++)); do
  [ -n "$base" ] && run A_plain "$base" "$dir/plain.pfm"
  run B_plain "$rf" "$dir/plain.pfm"
  run B_wrap "$rf" "$dir/wrap.pfm"
done
echo "load after: $(uptime)"
for label in ${base:+A_plain} B_plain B_wrap; do
  printf '%-10s median wall %7.2f s  median cpu %7.2f s\n' "$label" \
      "$(echo "${walls[$label]}" | median)" "$(echo "${cpus[$label]}" | median)"
done
if [ -n "$base" ]; then
  if diff -r "$dir/out_A_plain" "$dir/out_B_plain" >/dev/null; then
    echo "without the field: A's and B's outputs are the same bytes"
  else
    echo "without the field: A's and B's outputs DIFFER"; exit 1
  fi
fi

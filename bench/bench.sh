#!/usr/bin/env bash
# bench/bench.sh — run any graph on a synthetic scan and report per-stage figures.
#
#   bench/bench.sh CASE.yaml [--width W] [--height H] [--threads N] [--memory SIZE]
#                  [--cap SIZE] [--keep] [-- extra rangeflow run flags]
#
# CASE is a graph (bench/cases/*.yaml or graphs/*.yaml) that reads ${in} and writes ${out}.
# It builds the release preset if needed, synthesizes the scan once (cached in $BENCH_DIR, default
# /tmp/rangeflow-bench), measures the machine's own limits on that file (sequential read of the
# input, memory copy of the same size), then runs the graph under ../shared/tools/memcap when it is
# there (--cap, default 1G) and prints rangeflow's per-node table plus peak RSS from memcap.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
case_file=""; width=18000; height=3200; threads=2; memory=1GiB; cap=1G; keep=0; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) case_file=$1; shift ;;
  esac
done
[ -n "$case_file" ] || { echo "bench.sh: give a CASE.yaml (see --help)" >&2; exit 2; }
bin="$root/build/release/engine/cli/rangeflow"
if [ ! -x "$bin" ]; then
  (cd "$root" && cmake --preset release >/dev/null && cmake --build --preset release --target rangeflow >/dev/null)
fi
dir=${BENCH_DIR:-/tmp/rangeflow-bench}
mkdir -p "$dir"
scan="$dir/scan_${width}x${height}.pfm"
if [ ! -f "$scan" ]; then
  echo "== synth $width x $height -> $scan"
  "$bin" synth --width "$width" --height "$height" --out "$scan"
fi
size=$(stat -c %s "$scan")
echo "== machine limits on this file ($((size / 1048576)) MiB)"
dd if="$scan" of=/dev/null bs=16M 2>&1 | tail -n 1 | sed 's/^/  read (page cache warm): /'
dd if=/dev/zero of=/dev/null bs=16M count=$(( (size + 16777215) / 16777216 )) 2>&1 | tail -n 1 |
  sed 's/^/  memory copy, same size: /'
work="$dir/work.$$"
out="$dir/out.$$.pfm"
memcap="$root/../shared/tools/memcap"
cmd=("$bin" run "$case_file" --var "in=$scan" --var "out=$out" --threads "$threads"
     --memory "$memory" --work "$work" --progress never "${extra[@]}")
echo "== ${cmd[*]}"
if [ -x "$memcap" ]; then
  "$memcap" --limit "$cap" -- "${cmd[@]}"
else
  /usr/bin/env time -v "${cmd[@]}" 2> >(grep -E "Maximum resident|Elapsed" >&2)
fi
echo "== metrics: $work/metrics.json"
[ "$keep" = 1 ] || rm -rf "$out" "$out.json"

#!/usr/bin/env bash
# bench/parts-index-bench.sh — what one voxels part's start-up costs with many scans x many voxels
# (README, "Running as parts"), for two rangeflow binaries A and B: graphs/parthenon.yaml on N small
# synthetic scans (rings around the temple, as bench/scale-bench.sh places them) on a fine grid.
# Per binary, in a work directory of its own (each writes its own checkpoint format), the scans
# phase runs once (--part scans:1/1); then voxels:1/V runs R times, A and B alternately, each
# time from scratch (its segment, merge's checkpoints and its folder deleted before). Its
# start-up — discover the scans, read the journal, read bin's shard indexes, form its groups —
# ends when its first voxel starts merging: the process's wall beyond metrics.json's run
# wall_seconds (before the run clock starts, and the metrics written at its end) plus the
# earliest `first` of merge's units in timeline.json (on the run clock). --keep reuses the scans
# phase of an earlier invocation with the same scans.
#
#   bench/parts-index-bench.sh --a BIN --b BIN [--scans N] [--width W] [--height H]
#                              [--voxel SIZE] [--voxel-parts V] [--runs R] [--keep]
#
# Defaults: 120 scans of 600 x 107, 1 m voxels (38 x 21 x 13), V = 4, R = 3, one thread and
# --memory 1GiB a run. Prints per run its start-up, wall, CPU seconds (user + sys) and cores busy
# (CPU s / wall s), with the load; per binary the medians, and what the part read of bin's shard
# indexes: merge's `shard_index_bytes_read` where the binary counts it, else the whole index and
# end records of every checkpoint (what a reader of the whole index reads).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
a=""; b=""; keep=0; scans=120; width=600; height=107; voxel=1; voxel_parts=4; runs=3
while [ $# -gt 0 ]; do
  case "$1" in
    --a) a=$2; shift 2 ;;
    --b) b=$2; shift 2 ;;
    --scans) scans=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --voxel) voxel=$2; shift 2 ;;
    --voxel-parts) voxel_parts=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,19p' "$0"; exit 0 ;;
    *) echo "parts-index-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for bin in "$a" "$b"; do
  [ -x "$bin" ] || { echo "parts-index-bench.sh: give two rangeflow binaries: --a BIN --b BIN" >&2; exit 2; }
done
. "$here/ring-scans.sh"
read -r nx ny nz < <(temple_voxels "$voxel")
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/parts_index_${width}x${height}
ring_scans "$b" "$dir" "$scans" "$width" "$height" >/dev/null
part="voxels:1/$voxel_parts"; label="voxels-1-of-$voxel_parts"
flags() {  # WORK
  echo "$root/graphs/parthenon.yaml" --var "scans=$dir/scans/*.pfm" --var "out=$1/out" \
       --var "voxel_size=$voxel" --var "nx=$nx" --var "ny=$ny" --var "nz=$nz" --var min_triangles=0 \
       --threads 1 --memory 1GiB --work "$1" --progress never -q
}
echo "== $scans scans of ${width}x${height}, ${voxel} m voxels ($nx x $ny x $nz), part $part," \
     "load $(cut -d' ' -f1-3 /proc/loadavg)"
for side in a b; do
  bin=${!side}; work="$dir/work_$side"
  [ "$keep" = 1 ] && [ -s "$work/journal.d/scans-1-of-1" ] && continue
  rm -rf "$work"
  # shellcheck disable=SC2046
  "$bin" run $(flags "$work") --part scans:1/1 2>"$dir/log_$side"
done
: >"$dir/figures"
for ((r = 1; r <= runs; r++)); do
  for side in a b; do
    bin=${!side}; work="$dir/work_$side"
    rm -rf "$work"/journal.d/voxels-* "$work/checkpoints/merge" "$work"/parts/voxels-*
    load=$(cut -d' ' -f1 /proc/loadavg)
    # shellcheck disable=SC2046
    /usr/bin/time -f '%e %U %S' -o "$dir/time" "$bin" run $(flags "$work") --part "$part" \
      2>>"$dir/log_$side" || { echo "== $side run $r failed: $(cat "$dir/time")" >&2; exit 1; }
    read -r wall user sys < <(tail -1 "$dir/time")
    first=$(grep -o '"node":"merge","units":\[.*' "$work/parts/$label/timeline.json" |
            grep -o '"first":[0-9.]*' | awk -F: 'NR == 1 || $2 < m { m = $2 } END { print m }')
    clock=$(grep -o '"wall_seconds": *[0-9.]*' "$work/parts/$label/metrics.json" |
            awk -F: 'NR == 1 { print $2 + 0 }')
    startup=$(awk -v w="$wall" -v c="$clock" -v f="$first" 'BEGIN { print w - c + f }')
    echo "$side $wall $user $sys $startup" >>"$dir/figures"
    awk -v s="$side" -v w="$wall" -v u="$user" -v y="$sys" -v l="$load" -v t="$startup" 'BEGIN {
      printf "== %s run %d: start-up %.2f s, %.2f s wall, %.2f CPU s, %.2f cores busy (load %s)\n", s, '"$r"', t, w, u + y, (u + y) / w, l }'
  done
done
for side in a b; do
  work="$dir/work_$side"
  awk -v s="$side" '$1 == s { w[++n] = $2; c[n] = $3 + $4; t[n] = $5 }
    function median(v, n,   i, j, x) { for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++)
      if (v[j] < v[i]) { x = v[i]; v[i] = v[j]; v[j] = x }; return v[int((n + 1) / 2)] }
    END { printf "== %s median of %d: start-up %.2f s, %.2f s wall, %.2f CPU s\n", s, n, median(t, n),
                 median(w, n), median(c, n) }' "$dir/figures"
  metrics="$work/parts/$label/metrics.json"
  counter() { grep -o "\"$1\": *[0-9]*" "$metrics" | grep -o '[0-9]*$' || true; }
  count=0; index_bytes=0
  for f in "$work"/checkpoints/bin/*; do
    size=$(stat -c %s "$f")
    index_at=$(od -An -tu8 -j $((size - 12)) -N 8 "$f" | tr -d ' ')
    count=$((count + 1)); index_bytes=$((index_bytes + size - index_at))
  done
  read_bytes=$(counter shard_index_bytes_read)
  if [ -n "$read_bytes" ]; then
    echo "== $side: $count checkpoints of bin, $(counter shard_indexes_read) indexes read, $read_bytes bytes of them (shard_index_bytes_read)"
  else
    echo "== $side: $count checkpoints of bin, $(counter shard_indexes_read) indexes read, $index_bytes bytes of them (each one's index and end records, whole)"
  fi
  echo "== $side: the part merged $(grep -ao '"node":"merge"' "$work/journal.d/$label" | wc -l) voxels;" \
       "the journal it read: $(cat "$work"/journal.d/scans-* | wc -c) bytes"
done

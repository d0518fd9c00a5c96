#!/usr/bin/env bash
# bench/decimate-compare.sh — decimate's per-voxel levels (seams locked) against one
# meshopt_simplify call on the whole welded mesh at the same share of faces (issue 12): faces,
# distance to the full mesh, and the whole-mesh call's time and peak RSS under a memory cap.
#
#   bench/decimate-compare.sh --out DIR [--levels "20pct 10pct 5pct"] [--samples N]
#                             [--max-error M] [--cap SIZE] [--work DIR] [--build DIR]
#
# DIR is the ${out} of a graphs/parthenon.yaml run: merged.ply (the full level, welded) and
# merged_<level>.ply. For each level, ratio = faces(merged_<level>.ply) / faces(merged.ply)
# from the PLY headers; `rangeflow-simplify whole` simplifies merged.ply to that ratio (error
# limit --max-error, default 0.05 m, parthenon.yaml's max_error for decimate) under /usr/bin/time and
# ../shared/tools/memcap --limit SIZE (default 1G). A run the cap kills is reported as killed
# and run again without the cap, so that its result and real peak can still be measured. Then
# `rangeflow-simplify distance` from each result (ours: merged_<level>.ply; whole: its output)
# to merged.ply, with --samples points on its triangles (default 1000000). Prints a table:
# faces ours/whole, mean and max distance ours/whole (mm), the whole-mesh call's seconds, the
# process's wall seconds and peak RSS, and whether it fit under the cap. The whole-mesh results
# and each tool's output go to $BENCH_DIR/decimate-compare (default /tmp/rangeflow-bench).
# --work DIR, the run's work directory, adds our side's cost from its metrics.json: decimate's
# busy seconds and peak accounted memory (all levels of all voxels at once) and the run's peak
# RSS (the whole graph, under its --memory budget).
# --build DIR names a build tree with bench/rangeflow-simplify (default build/release, built
# with the release preset if missing).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
out=""; levels="20pct 10pct 5pct"; samples=1000000; max_error=0.05; cap=1G
build="$root/build/release"; work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --levels) levels=$2; shift 2 ;;
    --samples) samples=$2; shift 2 ;;
    --max-error) max_error=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) echo "decimate-compare.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "decimate-compare.sh: give --out DIR (see --help)" >&2; exit 2; }
full="$out/merged.ply"
[ -f "$full" ] ||
  { echo "decimate-compare.sh: no $full (run graphs/parthenon.yaml first)" >&2; exit 2; }
metrics="$work/metrics.json"
[ -z "$work" ] || [ -f "$metrics" ] || { echo "decimate-compare.sh: no $metrics" >&2; exit 2; }
simplify="$build/bench/rangeflow-simplify"
if [ ! -x "$simplify" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow-simplify >/dev/null)
  simplify="$root/build/release/bench/rangeflow-simplify"
fi
memcap="$root/../shared/tools/memcap"
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/decimate-compare
mkdir -p "$dir"

# The face count in a PLY header (the header is text and short; binary data follows it).
faces_of() {
  head -c 4096 "$1" | LC_ALL=C awk '/^end_header/ { exit }
    $1 == "element" && $2 == "face" { print $3; found = 1 } END { exit !found }' ||
    { echo "decimate-compare.sh: $1 has no face count in its header" >&2; exit 1; }
}
# A number from a one-line JSON object: `json_number FILE KEY [GROUP]` (KEY inside "GROUP": {...}).
json_number() {
  local text
  text=$(cat "$1")
  [ $# -lt 3 ] || text=$(grep -o "\"$3\": {[^}]*}" <<<"$text")
  grep -o "\"$2\": [-0-9.eE+]*" <<<"$text" | head -n 1 | awk '{ print $2 }'
}
# Runs `rangeflow-simplify distance` from $1 to merged.ply, its JSON to $2.
distance() {
  echo "== distance $1 -> $full" >&2
  "$simplify" distance --mesh "$1" --to "$full" --samples "$samples" --json >"$2"
}

full_faces=$(faces_of "$full")
echo "== $full: $full_faces faces; levels: $levels; ${samples} samples a mesh; whole capped at $cap"
rows=()
for level in $levels; do
  ours="$out/merged_$level.ply"
  [ -f "$ours" ] || { echo "decimate-compare.sh: no $ours" >&2; exit 1; }
  ours_faces=$(faces_of "$ours")
  ratio=$(awk -v a="$ours_faces" -v b="$full_faces" 'BEGIN { printf "%.9f", a / b }')
  whole="$dir/whole_$level.ply"; rm -f "$whole"
  cmd=("$simplify" whole --in "$full" --ratio "$ratio" --max-error "$max_error" --out "$whole"
       --json)
  echo "== $level: ${cmd[*]}"
  fit="no cap"; rc=0
  if [ -x "$memcap" ]; then
    /usr/bin/time -f "%e %U %S %M" -o "$dir/whole_$level.time" \
        "$memcap" --limit "$cap" -- "${cmd[@]}" >"$dir/whole_$level.json" \
        2>"$dir/whole_$level.stderr" || rc=$?
    sed 's/^/   /' "$dir/whole_$level.stderr"
    if [ "$rc" = 0 ]; then
      fit="yes"
    elif [ "$rc" = 137 ] || grep -q 'oom_kills=[1-9]' "$dir/whole_$level.stderr"; then
      fit="killed"; rc=0
      echo "== $level: killed at $cap; again without the cap"
    fi
  fi
  if [ "$fit" != "yes" ] && [ "$rc" = 0 ]; then
    /usr/bin/time -f "%e %U %S %M" -o "$dir/whole_$level.time" "${cmd[@]}" \
        >"$dir/whole_$level.json" 2>"$dir/whole_$level.stderr" || rc=$?
  fi
  if [ "$rc" != 0 ]; then
    echo "decimate-compare.sh: whole failed (exit $rc):" >&2
    cat "$dir/whole_$level.stderr" >&2
    exit 1
  fi
  distance "$ours" "$dir/ours_$level.distance.json"
  distance "$whole" "$dir/whole_$level.distance.json"
  read -r wall _ _ _ <"$dir/whole_$level.time"
  rows+=("$(printf '%-6s %10s %10s %9.4f %9.4f %9.4f %9.4f %8.2f %8.2f %9.0f  %s' "$level" \
    "$ours_faces" "$(json_number "$dir/whole_$level.json" faces)" \
    "$(json_number "$dir/ours_$level.distance.json" mean_mm all)" \
    "$(json_number "$dir/whole_$level.distance.json" mean_mm all)" \
    "$(json_number "$dir/ours_$level.distance.json" max_mm all)" \
    "$(json_number "$dir/whole_$level.distance.json" max_mm all)" \
    "$(json_number "$dir/whole_$level.json" simplify_seconds)" "$wall" \
    "$(json_number "$dir/whole_$level.json" peak_rss_mib)" "$fit")")
done
echo
echo "distance to merged.ply ($full_faces faces): vertices and $samples area samples of each mesh"
printf '%-6s %10s %10s %9s %9s %9s %9s %8s %8s %9s  %s\n' level "faces" "faces" "mean mm" \
  "mean mm" "max mm" "max mm" "whole" "whole" "whole" "whole"
printf '%-6s %10s %10s %9s %9s %9s %9s %8s %8s %9s  %s\n' "" ours whole ours whole ours whole \
  "call s" "wall s" "peak MiB" "under $cap"
printf '%s\n' "${rows[@]}"
if [ -n "$work" ]; then
  # metrics.json has one key a line; a node's keys follow its "op".
  awk '/"peak_rss_bytes"/ && !rss { gsub(/,/, ""); rss = $2 }
       /"op": "decimate"/ { node = 1 }
       node && /"busy_seconds"/ { gsub(/,/, ""); busy = $2 }
       node && /"peak_accounted_bytes"/ { gsub(/,/, ""); accounted = $2; node = 0 }
       END { printf "ours: decimate busy %.2f s for every level of every voxel, peak accounted " \
                    "%.0f MiB; the whole run peaked at %.0f MiB RSS\n",
                    busy, accounted / 1048576, rss / 1048576 }' "$metrics"
fi

#!/usr/bin/env bash
# bench/finish-bench.sh — the seed's last phase stage by stage: graphs/parthenon.yaml on the four
# scans of bench/merge-bench.sh, with the voxel meshes also written after merge, clean and
# fill_holes, then every stage and every level measured against the true surface.
#
#   bench/finish-bench.sh [--width W] [--height H] [--threads N] [--memory SIZE] [--cap SIZE]
#                         [--stride N] [-- extra rangeflow run flags]
#
# Defaults: 18000 x 3200 scans (58 M points each), 2 threads, --memory 1GiB under
# ../shared/tools/memcap --limit 1G; accuracy and completeness from every 16th noiseless reference
# point inside the structure's grid (--stride). Scans are cached in $BENCH_DIR (default
# /tmp/rangeflow-bench) with merge-bench.sh's. Prints the run's per-node table, its wall, CPU
# seconds, cores busy and peak RSS (/usr/bin/time under memcap), then one row per stage: faces,
# components (and those under 100 triangles), boundary loops by size, boundary edges on voxel
# faces, accuracy (mean, RMS, p95, max in mm) and completeness within 1 cm.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
width=18000; height=3200; threads=2; memory=1GiB; cap=1G; stride=16; extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --stride) stride=$2; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "finish-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build="$root/build/release"
if [ ! -x "$build/engine/cli/rangeflow" ] || [ ! -x "$build/bench/rangeflow-accuracy" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow rangeflow-accuracy >/dev/null)
fi
bin="$build/engine/cli/rangeflow"
accuracy="$build/bench/rangeflow-accuracy"
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/temple4_${width}x${height}
mkdir -p "$dir/scans" "$dir/truth"
scanners=("-20,-12,1.7" "20,-12,1.7" "20,12,1.7" "-20,12,1.7")
for k in 0 1 2 3; do
  [ -f "$dir/scans/s$k.pfm" ] || "$bin" synth --width "$width" --height "$height" \
      --scanner "${scanners[$k]}" --seed $((k + 1)) --out "$dir/scans/s$k.pfm" >/dev/null
  [ -f "$dir/truth/t$k.pfm" ] || "$bin" synth --width "$width" --height "$height" \
      --scanner "${scanners[$k]}" --seed $((k + 1)) --noise 0,0 --dropout 0 \
      --out "$dir/truth/t$k.pfm" >/dev/null
done

# parthenon.yaml as shipped, plus a write_ply after each stage before decimate.
graph="$dir/finish-stages.yaml"
cat "$root/graphs/parthenon.yaml" - >"$graph" <<'EOF'
  - { id: raw_ply,   op: write_ply,  inputs: [merge],    params: { dir: "${out}/raw" } }
  - { id: clean_ply, op: write_ply,  inputs: [clean],    params: { dir: "${out}/clean" } }
  - { id: holes_ply, op: write_ply,  inputs: [holes],    params: { dir: "${out}/holes" } }
EOF
out="$dir/finish"; work="$dir/finish-work"
rm -rf "$out" "$work"
cmd=("$bin" run "$graph" --var "scans=$dir/scans/s*.pfm" --var "out=$out"
     --threads "$threads" --memory "$memory" --work "$work" --progress never "${extra[@]}")
echo "== ${cmd[*]}"
times="$dir/finish-times"
/usr/bin/time -f "%e %U %S %M" -o "$times" "$root/../shared/tools/memcap" --limit "$cap" -- "${cmd[@]}"
awk '{ printf "== run: %.1f s wall, %.1f CPU s, %.2f cores busy, peak RSS %.0f MiB (memcap %s)\n",
       $1, $2 + $3, ($1 > 0 ? ($2 + $3) / $1 : 0), $4 / 1024, cap }' cap="$cap" "$times"
du -sh "$out" | sed 's/^/== output: /'

# The value of "key": in a one-line JSON object (the first occurrence).
field() { grep -o "\"$1\": [-0-9.e+]*" <<<"$2" | head -n 1 | sed 's/.*: //'; }
loops() { grep -o '"boundary_loops_by_edges": {[^}]*}' <<<"$1" | sed 's/.*{//; s/}//; s/"//g; s/, / /g'; }
printf '\n%-7s %10s %8s %8s %7s %9s %8s %8s %8s %8s %7s  %s\n' stage faces comps "<100tri" loops \
  "face-edges" "mean mm" "rms mm" "p95 mm" "max mm" "compl" "loops by edges"
for stage in raw clean holes voxels/full voxels/20pct voxels/10pct voxels/5pct; do
  # adjust_frame in parthenon.yaml subtracts the anchor (-18.9, -10.5, -0.5); the grid's origin is
  # the frame's 0,0,0.
  report=$("$accuracy" --mesh-dir "$out/$stage" --reference "$dir"/truth/t*.pfm \
      --translate 18.9,10.5,0.5 --stride "$stride" --box -18.9,-10.5,-0.5,18.9,10.5,12.1 \
      --topology --grid 0,0,0,4.2 --min-triangles 100 --json)
  printf '%-7s %10s %8s %8s %7s %9s %8s %8s %8s %8s %7s  %s\n' "${stage#voxels/}" \
    "$(field faces "$report")" "$(field components "$report")" \
    "$(field components_below_min_triangles "$report")" "$(field boundary_loops "$report")" \
    "$(field boundary_edges_on_voxel_faces "$report")" "$(field mean_mm "$report")" \
    "$(field rms_mm "$report")" "$(field p95_mm "$report")" "$(field max_mm "$report")" \
    "$(field completeness "$report")" "$(loops "$report")"
done

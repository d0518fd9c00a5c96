#!/usr/bin/env bash
# bench/scale-bench.sh — many scans on a fine grid: graphs/parthenon.yaml with N synthetic scans
# on rings around the temple, under a hard memory cap and a small descriptor limit, then an
# unchanged rerun of the same job.
#
#   bench/scale-bench.sh [--scans N] [--width W] [--height H] [--voxel SIZE] [--threads T]
#                        [--memory SIZE] [--cap SIZE] [--nofile N] [--no-rerun] [--cold]
#                        [-- extra rangeflow run flags]
#
# Defaults: 30 scans of 1800 x 320, 1 m voxels (38 x 21 x 13 = 10,374 over the temple's box),
# 2 threads, --memory 1GiB under ../shared/tools/memcap --limit 1G and `ulimit -n 256`.
# --voxel 4.2 gives the seed's 9 x 5 x 3 grid. Up to 30 scans share the first ring, evenly
# spread around it (so 4 scans see the temple from four sides, as 24 do on average); each further
# 30 make a ring of their own. --cold drops the page cache before the run (needs root), so the
# scans are read from disk whatever their number. Scans are cached in $BENCH_DIR (default
# /tmp/rangeflow-bench); the work directory and output go there too and are removed first.
# Prints rangeflow's per-node table, memcap's peak RSS, the peak number of open descriptors and
# the peak disk use under --work (both sampled every 0.2 s), CPU seconds and cores busy
# (/usr/bin/time), and the same for the rerun. Scans of 1800 x 320 are much coarser than the
# 1.2 cm lattice and merge into pieces smaller than parthenon.yaml's clean drops (100 triangles):
# give `-- --var min_triangles=0` to keep them.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
scans=30; width=1800; height=320; voxel=1; threads=2; memory=1GiB; cap=1G; nofile=256; rerun=1
cold=0
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --scans) scans=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --voxel) voxel=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    --nofile) nofile=$2; shift 2 ;;
    --no-rerun) rerun=0; shift ;;
    --cold) cold=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
    *) echo "scale-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
build="$root/build/release"
bin=${RANGEFLOW_BIN:-$build/engine/cli/rangeflow}
if [ ! -x "$bin" ]; then
  (cd "$root" && cmake --preset release >/dev/null &&
   cmake --build --preset release --target rangeflow >/dev/null)
fi

# Whole voxels of `voxel` metres over the temple's box (ring-scans.sh).
. "$here/ring-scans.sh"
read -r nx ny nz < <(temple_voxels "$voxel")

# Rings of scanners around the temple: 30 a ring, each ring wider and higher than the one before;
# fewer than 30 scans spread evenly over the first ring.
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/rings_${width}x${height}
list="$dir/list_$scans"
ring_scans "$bin" "$dir" "$scans" "$width" "$height" >"$list"
# read_pfm takes a glob: link this run's scans into one folder.
in="$dir/in_$scans"; rm -rf "$in"; mkdir -p "$in"
while read -r f; do ln -s "$f" "$in/$(basename "$f")"; done <"$list"

out="$dir/out"; work="$dir/work"
rm -rf "$out" "$work"
cmd=("$bin" run "$root/graphs/parthenon.yaml" --var "scans=$in/*.pfm" --var "out=$out"
     --var "voxel_size=$voxel" --var "nx=$nx" --var "ny=$ny" --var "nz=$nz"
     --threads "$threads" --memory "$memory" --work "$work" --progress never "${extra[@]}")

# Runs the command under memcap and the descriptor limit, sampling descriptors and disk use.
measured() {
  local label=$1 peak_fd=0 peak_disk=0 pid fds disk
  echo "== $label: ${cmd[*]}"
  echo "== $scans scans of ${width}x${height}, ${voxel} m voxels ($nx x $ny x $nz = $((nx * ny * nz))), ulimit -n $nofile"
  local start=$SECONDS times="$dir/times"
  # /usr/bin/time counts the CPU seconds of memcap's child (rangeflow): cores busy = CPU / wall.
  ( ulimit -n "$nofile" && exec /usr/bin/time -f "%e %U %S" -o "$times" \
      "$root/../shared/tools/memcap" --limit "$cap" -- "${cmd[@]}" ) &
  local runner=$!
  while kill -0 "$runner" 2>/dev/null; do
    for pid in $(pgrep -f -- "--work $work" || true); do
      fds=$(ls "/proc/$pid/fd" 2>/dev/null | wc -l || true)
      [ "$fds" -gt "$peak_fd" ] && peak_fd=$fds
    done
    disk=$(du -sk "$work" 2>/dev/null | tail -n 1 | cut -f1 || true)
    [ "${disk:-0}" -gt "$peak_disk" ] && peak_disk=$disk
    sleep 0.2
  done
  local rc=0
  wait "$runner" || rc=$?
  echo "== $label: exit $rc, $((SECONDS - start)) s, peak open descriptors $peak_fd," \
       "peak disk under --work $((peak_disk / 1024)) MiB, output $(du -sh "$out" 2>/dev/null | cut -f1)"
  awk '{ printf "== %s: %.1f s wall, %.1f CPU s (user %.1f + sys %.1f), %.2f cores busy\n",
         l, $1, $2 + $3, $2, $3, ($1 > 0 ? ($2 + $3) / $1 : 0) }' l="$label" "$times" || true
  return $rc
}
if [ "$cold" = 1 ]; then
  sync && echo 1 >/proc/sys/vm/drop_caches ||
    { echo "scale-bench.sh: --cold needs root (writes /proc/sys/vm/drop_caches)" >&2; exit 2; }
  echo "== page cache dropped: scans are read from disk"
fi
measured "run"
if [ "$rerun" = 1 ]; then
  measured "unchanged rerun"
  grep -o '"read_back_bytes": [0-9]*\|"spilled_bytes": [0-9]*\|"reused_streams": [0-9]*' \
      "$work/metrics.json" | sort | uniq -c | sed 's/^/== rerun metrics: /' || true
fi

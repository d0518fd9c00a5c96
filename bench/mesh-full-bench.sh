#!/usr/bin/env bash
# bench/mesh-full-bench.sh — one full-resolution scan through graphs/mesh_full.yaml, binaries A
# and B alternated, at 1 and 2 threads, each run under ../shared/tools/memcap --limit 1G (--cap).
#
#   bench/mesh-full-bench.sh [--runs N] [--threads "1 2"] [--width W] [--height H]
#                            [--probe-disk] [--cap LIMIT|none] BIN_A BIN_B
#
# Defaults: 3 runs of each (binary, threads), 18000 x 3200 (the seed's scan size). The scan is
# made once with BIN_A's `synth` and cached in $BENCH_DIR (default /tmp/rangeflow-bench); each
# run's output and work directory go there too, removed before the run. Prints one line per run
# (wall, CPU s = user + sys of rangeflow from /usr/bin/time, cores busy = CPU s / wall, peak RSS
# from memcap, bytes the run wrote and read through the file system (/usr/bin/time's %O and %I:
# bytes dirtied, less those of files removed before they reached the disk), write_ply's face
# bytes kept in memory and in temporaries, busy seconds per node from metrics.json) with the
# load average before it, then the medians per (binary, threads). --probe-disk first writes
# 1 GiB into $BENCH_DIR with dd and fdatasync and prints the MB/s: the disk's write bandwidth,
# which bounds the wall of a run that must make its output durable. Ends by checking that A's
# and B's last outputs hold the same meshes (bench/compare-ply-dirs.py). --cap none runs without
# memcap (peak RSS is then rangeflow's own figure): for $BENCH_DIR on a tmpfs, whose pages a
# cgroup would charge to the run, to see the run without the disk.
# $MEMCAP names memcap if it is not at ../shared/tools/memcap beside the repository.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
runs=3; threads="1 2"; width=18000; height=3200; probe=0; cap=1G
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --probe-disk) probe=1; shift ;;
    --cap) cap=$2; shift 2 ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    -*) echo "mesh-full-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    *) break ;;
  esac
done
[ $# -eq 2 ] || { echo "mesh-full-bench.sh: give two binaries, BIN_A BIN_B (see --help)" >&2; exit 2; }
bins=("$1" "$2")
memcap=${MEMCAP:-$root/../shared/tools/memcap}
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/mesh_full_${width}x${height}
mkdir -p "$dir"
scan="$dir/s0.pfm"
[ -f "$scan" ] || "${bins[0]}" synth --width "$width" --height "$height" --out "$scan" >/dev/null
results="$dir/results.txt"
: >"$results"
if [ "$probe" = 1 ]; then
  echo "disk: $(dd if=/dev/zero of="$dir/probe" bs=4M count=256 conv=fdatasync 2>&1 | tail -1)"
  rm -f "$dir/probe"
fi

one_run() {  # label binary threads
  local label=$1 bin=$2 t=$3 out="$dir/out_$1" work="$dir/work_$1" times="$dir/times"
  rm -rf "$out" "$work"
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  local wrap=("$memcap" --limit "$cap" --)
  [ "$cap" = none ] && wrap=()
  /usr/bin/time -f "%e %U %S %O %I" -o "$times" "${wrap[@]}" \
      "$bin" run "$root/graphs/mesh_full.yaml" --var "scans=$scan" --var "out=$out" \
      --work "$work" --threads "$t" --progress never >"$dir/log_$label" 2>&1
  local rss
  rss=$(grep -o 'peak_rss=[0-9]* MiB' "$dir/log_$label" | tr -dc '0-9' || true)
  [ -n "$rss" ] || rss=$(grep -o 'peak RSS [0-9]*' "$dir/log_$label" | tr -dc '0-9' || true)
  python3 - "$work/metrics.json" "$times" "$label" "$t" "$rss" "$load" <<'EOF' | tee -a "$results"
import json, sys
metrics, times, label, threads, rss, load = sys.argv[1:]
wall, user, sys_s, fs_out, fs_in = (float(x) for x in open(times).read().split()[-5:])
nodes = json.load(open(metrics))["nodes"]
busy = " / ".join(f"{n['busy_seconds']:.2f}" for n in nodes)
ply = next(n for n in nodes if n["op"] == "write_ply").get("counters", {})
faces = (f"faces in memory {ply['face_bytes_in_memory'] / 1e6:.0f} MB, in temporaries "
         f"{ply['face_bytes_in_temporaries'] / 1e6:.0f} MB" if "face_bytes_in_memory" in ply
         else "faces in temporaries (all)")
cpu = user + sys_s
print(f"{label} threads={threads} wall={wall:.2f} cpu={cpu:.2f} busy_cores={cpu / wall:.2f} "
      f"rss_mib={rss} fs_out_gb={fs_out * 512 / 1e9:.2f} fs_in_gb={fs_in * 512 / 1e9:.2f} "
      f"load={load} busy_s({'/'.join(n['id'] for n in nodes)})={busy} {faces}")
EOF
}

for ((r = 1; r <= runs; r++)); do
  for t in $threads; do
    one_run A "${bins[0]}" "$t"
    one_run B "${bins[1]}" "$t"
  done
done
echo "== medians"
python3 - "$results" <<'EOF'
import re, statistics, sys
rows = {}
for line in open(sys.argv[1]):
    f = dict(re.findall(r"(\w+)=([\d.]+)", line))
    rows.setdefault((line.split()[0], f["threads"]), []).append(f)
for (label, t), fs in sorted(rows.items(), key=lambda kv: (kv[0][1], kv[0][0])):
    med = lambda k: statistics.median(float(f[k]) for f in fs)
    print(f"{label} threads={t} runs={len(fs)} wall={med('wall'):.2f} cpu={med('cpu'):.2f} "
          f"busy_cores={med('busy_cores'):.2f} rss_mib={med('rss_mib'):.0f} "
          f"fs_out_gb={med('fs_out_gb'):.2f} fs_in_gb={med('fs_in_gb'):.2f}")
EOF
python3 "$here/compare-ply-dirs.py" "$dir/out_A" "$dir/out_B"

#!/usr/bin/env bash
# bench/report-bench.sh — what the run report costs (issue 14): graphs/parthenon.yaml on four
# synthetic scans (the scans of bench/finish-bench.sh), run alternately by an OLD binary (without
# the timeline and the report) and a NEW one, under memcap; per run the wall, CPU seconds
# (user + sys), cores busy, peak RSS and the 1-minute load; for NEW also the sizes of report.html
# and timeline.json and what `rangeflow report WORK` takes to write the page again. Then medians.
#
#   bench/report-bench.sh --old BIN [--new BIN] [--rounds N] [--width W] [--height H]
#                         [--threads N] [--memory SIZE] [--cap SIZE]
#
# Defaults: --new build/release's rangeflow, 3 rounds (each round runs both, in alternating
# order), 18000 x 3200 scans, 2 threads, --memory 1GiB under ../shared/tools/memcap --limit 1G.
# Scans are cached in $BENCH_DIR (default /tmp/rangeflow-bench); $MEMCAP overrides where memcap is
# (default ../shared/tools/memcap beside the checkout).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
old=""; new="$root/build/release/engine/cli/rangeflow"; rounds=3
width=18000; height=3200; threads=2; memory=1GiB; cap=1G
while [ $# -gt 0 ]; do
  case "$1" in
    --old) old=$2; shift 2 ;;
    --new) new=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    --width) width=$2; shift 2 ;;
    --height) height=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --memory) memory=$2; shift 2 ;;
    --cap) cap=$2; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "report-bench.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$old" ] || { echo "report-bench.sh: --old BIN is required (a rangeflow without the report)" >&2; exit 2; }
for b in "$old" "$new"; do
  [ -x "$b" ] || { echo "report-bench.sh: $b is not an executable" >&2; exit 2; }
done
memcap=${MEMCAP:-$root/../shared/tools/memcap}
[ -x "$memcap" ] || { echo "report-bench.sh: no memcap at $memcap (set MEMCAP)" >&2; exit 2; }
dir=${BENCH_DIR:-/tmp/rangeflow-bench}/temple4_${width}x${height}
mkdir -p "$dir/scans"
scanners=("-20,-12,1.7" "20,-12,1.7" "20,12,1.7" "-20,12,1.7")
for k in 0 1 2 3; do
  [ -f "$dir/scans/s$k.pfm" ] || "$new" synth --width "$width" --height "$height" \
      --scanner "${scanners[$k]}" --seed $((k + 1)) --out "$dir/scans/s$k.pfm" >/dev/null
done
results="$dir/report-bench.txt"
: >"$results"

run_one() {  # $1 = old|new
  local which=$1 bin
  bin=$([ "$which" = old ] && echo "$old" || echo "$new")
  local out="$dir/report-out" work="$dir/report-work" times="$dir/report-times"
  rm -rf "$out" "$work"
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  /usr/bin/time -f "%e %U %S %M" -o "$times" "$memcap" --limit "$cap" -- \
    "$bin" run "$root/graphs/parthenon.yaml" --var "scans=$dir/scans/s*.pfm" --var "out=$out" \
    --threads "$threads" --memory "$memory" --work "$work" --progress never -q >/dev/null
  local html=0 timeline=0 regen="- - -"
  if [ "$which" = new ]; then
    html=$(stat -c %s "$work/report.html")
    timeline=$(stat -c %s "$work/timeline.json")
    /usr/bin/time -f "%e %U %S" -o "$dir/report-regen" "$bin" report "$work" >/dev/null
    regen=$(cat "$dir/report-regen")
  fi
  read -r wall user sys rss <"$times"
  read -r rwall ruser rsys <<<"$regen"
  echo "$which $wall $user $sys $rss $load $html $timeline $rwall" >>"$results"
  awk -v w="$which" -v l="$load" -v h="$html" -v t="$timeline" -v r="$rwall" '{
    printf "%-4s %7.1f s wall %7.1f CPU s %5.2f cores busy  peak RSS %4.0f MiB  load %s", w, $1, $2 + $3,
           ($1 > 0 ? ($2 + $3) / $1 : 0), $4 / 1024, l
    if (w == "new") printf "  report.html %.2f MB, timeline.json %.2f MB, rangeflow report %s s", h / 1e6, t / 1e6, r
    printf "\n" }' "$times"
}

for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) -eq 1 ]; then run_one old; run_one new; else run_one new; run_one old; fi
done
rm -rf "$dir/report-out" "$dir/report-work"
echo "medians over $rounds runs each:"
for which in old new; do
  grep "^$which " "$results" | awk -v w="$which" '
    { wall[NR] = $2; cpu[NR] = $3 + $4; rss[NR] = $5; html[NR] = $7; regen[NR] = $9 }
    function median(a, n,   i, j, t) { for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++) if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
                                     return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2 }
    END { n = NR; mw = median(wall, n); mc = median(cpu, n)
          printf "%-4s %7.1f s wall %7.1f CPU s %5.2f cores busy  peak RSS %4.0f MiB", w, mw, mc, mc / mw, median(rss, n) / 1024
          if (w == "new") printf "  report.html %.2f MB  rangeflow report %.2f s", median(html, n) / 1e6, median(regen, n)
          printf "\n" }'
done

#!/usr/bin/env bash
# bench/fuzz-campaign.sh — a fuzz campaign that accumulates over many sessions: the libFuzzer
# targets of tests/fuzz run in slices, round-robin, the target with the least CPU time so far
# first, and every finished slice is one line of a ledger, so the CPU hours per target add up
# however often the campaign is stopped and started again.
#
#   bash bench/fuzz-campaign.sh [--dir DIR] [--slice SECONDS] [--until WHEN] [--jobs N] [TARGET...]
#   bash bench/fuzz-campaign.sh [--dir DIR] --totals [--markdown]
#
#   --dir DIR       the campaign's directory, outside the repository (default $RANGEFLOW_FUZZ_CAMPAIGN):
#                   DIR/build (the fuzz build of this checkout), DIR/corpus/TARGET (inputs found),
#                   DIR/findings/TARGET, DIR/logs, DIR/ledger.tsv
#   --slice S       seconds of one slice (wall; default 300)
#   --until WHEN    start no slice after WHEN (anything `date -d` reads, e.g. 05:30); the last
#                   slice is shortened to end by then. Default: run until stopped.
#   --jobs N        slices run at the same time, each of a different target (default 1)
#   --totals        print the ledger's totals per target and exit (--markdown: as a table for
#                   bench/RESULTS.md)
#   $RANGEFLOW_FUZZ_BUILD  a fuzz build to use as it is (configured with -DRANGEFLOW_FUZZ=ON and
#                   built), instead of DIR/build
#
# ledger.tsv, one line per finished slice: date, target, cpu_s (user + sys of the fuzzer
# process, from /usr/bin/time), wall_s, execs, cov, ft, corpus, findings. A line is appended
# only once its slice has ended, in one write, so Ctrl-C or kill at any time leaves the ledger
# whole (the interrupted slice is not counted). Every fuzzer runs under `nice -n 19`, taking only
# CPU nobody else wants, with bench/fuzz.sh's limits: -malloc_limit_mb=64 -rss_limit_mb=1024
# -timeout=10 -max_len=16384; a finding's input goes to DIR/findings/TARGET.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
all_targets=(pfm ptx sidecar graph_yaml aln translations grid_file ply journal checkpoint spill_block)

usage() { sed -n '2,25p' "$0" >&2; exit 2; }
dir=${RANGEFLOW_FUZZ_CAMPAIGN:-}
slice=300
until_epoch=
jobs=1
totals_only=0
markdown=0
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --dir) [ $# -ge 2 ] || usage; dir=$2; shift 2 ;;
    --slice) [[ "${2:-}" =~ ^[0-9]+$ ]] && [ "$2" -ge 10 ] ||
               { echo "fuzz-campaign.sh: --slice wants whole seconds, at least 10" >&2; exit 2; }
             slice=$2; shift 2 ;;
    --until) until_epoch=$(date -d "${2:-}" +%s 2>/dev/null) ||
               { echo "fuzz-campaign.sh: --until '${2:-}' is not a time date(1) reads" >&2; exit 2; }
             shift 2 ;;
    --jobs) [[ "${2:-}" =~ ^[1-9][0-9]*$ ]] ||
              { echo "fuzz-campaign.sh: --jobs wants a positive number" >&2; exit 2; }
            jobs=$2; shift 2 ;;
    --totals) totals_only=1; shift ;;
    --markdown) markdown=1; shift ;;
    -h|--help) usage ;;
    -*) echo "fuzz-campaign.sh: unknown option '$1'" >&2; usage ;;
    *) [[ " ${all_targets[*]} " == *" $1 "* ]] ||
         { echo "fuzz-campaign.sh: unknown target '$1' (valid: ${all_targets[*]})" >&2; exit 2; }
       targets+=("$1"); shift ;;
  esac
done
[ -n "$dir" ] || { echo "fuzz-campaign.sh: give the campaign's directory: --dir DIR or" \
                        "RANGEFLOW_FUZZ_CAMPAIGN=DIR (outside the repository)" >&2; exit 2; }
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
# Checked before anything is created: a refused directory is not left behind in the checkout.
dir=$(realpath -m "$dir")
case "$dir/" in "$root"/*)
  echo "fuzz-campaign.sh: $dir is inside the repository; the campaign's corpus stays outside it" >&2
  exit 2 ;;
esac
mkdir -p "$dir"
ledger=$dir/ledger.tsv
ledger_header=$'date\ttarget\tcpu_s\twall_s\texecs\tcov\tft\tcorpus\tfindings'

# Totals per target: CPU and wall seconds, executions and findings summed over the slices; cov,
# ft and corpus of the target's last slice (each slice starts from the whole corpus, so its
# coverage is the campaign's so far).
print_totals() {
  if [ $markdown -eq 1 ]; then
    printf '| target | slices | CPU s | wall s | execs | execs per CPU s | cov | ft | corpus | findings | of 1 CPU-hour |\n'
    printf '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n'
  else
    printf '%-12s %6s %9s %9s %12s %8s %6s %7s %7s %8s %9s\n' target slices cpu_s wall_s execs \
      execs/cpu_s cov ft corpus findings of_1h
  fi
  local t
  for t in "${all_targets[@]}"; do
    awk -F'\t' -v t="$t" -v md="$markdown" '
      NR > 1 && $2 == t { n++; cpu += $3; wall += $4; execs += $5; cov = $6; ft = $7; corp = $8; f += $9 }
      END {
        fmt = md ? "| %s | %d | %.0f | %.0f | %d | %.0f | %s | %s | %s | %d | %.1f %% |\n" \
                 : "%-12s %6d %9.0f %9.0f %12d %8.0f %6s %7s %7s %8d %8.1f%%\n"
        printf fmt, t, n, cpu, wall, execs, (cpu > 0 ? execs / cpu : 0), (n ? cov : "-"),
               (n ? ft : "-"), (n ? corp : "-"), f, 100 * cpu / 3600
      }' "$ledger"
  done
}

[ -f "$ledger" ] || printf '%s\n' "$ledger_header" >"$ledger"
if [ $totals_only -eq 1 ]; then print_totals; exit 0; fi

# One campaign per directory: two would count each other's slices as their own choice.
exec 9>"$dir/campaign.lock"
flock -n 9 || { echo "fuzz-campaign.sh: another campaign runs in $dir" >&2; exit 1; }
rm -rf "$dir/running"
mkdir -p "$dir/running" "$dir/logs"

if [ -n "${RANGEFLOW_FUZZ_BUILD:-}" ]; then
  build=$RANGEFLOW_FUZZ_BUILD
else
  build=$dir/build
  if [ ! -f "$build/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++-14 \
      -DRANGEFLOW_FUZZ=ON -DRANGEFLOW_BUILD_TESTS=OFF -DRANGEFLOW_WERROR=ON >"$dir/logs/configure.log"
  fi
  nice -n 19 cmake --build "$build" -j2 >"$dir/logs/build.log" ||
    { echo "fuzz-campaign.sh: the fuzz build failed, see $dir/logs/build.log" >&2; exit 1; }
fi
for t in "${targets[@]}"; do
  [ -x "$build/tests/fuzz/fuzz_$t" ] ||
    { echo "fuzz-campaign.sh: $build/tests/fuzz/fuzz_$t is missing; build the fuzz targets" >&2; exit 1; }
done

# The target with the least CPU seconds in the ledger that no other job runs now.
pick_target() {
  local t best="" best_cpu="" cpu
  for t in "${targets[@]}"; do
    [ -e "$dir/running/$t" ] && continue
    cpu=$(awk -F'\t' -v t="$t" 'NR > 1 && $2 == t { s += $3 } END { printf "%.3f", s }' "$ledger")
    if [ -z "$best" ] || awk -v a="$cpu" -v b="$best_cpu" 'BEGIN { exit !(a < b) }'; then
      best=$t; best_cpu=$cpu
    fi
  done
  printf '%s' "$best"
}

run_slice() {  # TARGET SECONDS
  local t=$1 seconds=$2
  local exe=$build/tests/fuzz/fuzz_$t corpus=$dir/corpus/$t findings=$dir/findings/$t
  local stamp; stamp=$(date -u +%Y-%m-%dT%H:%M:%SZ)
  local log=$dir/logs/$stamp-$t.log times=$dir/logs/$stamp-$t.time
  mkdir -p "$corpus" "$findings"
  local before; before=$(find "$findings" -type f | wc -l)
  local status=0
  /usr/bin/time -f '%U %S %e' -o "$times" nice -n 19 "$exe" "$corpus" "$root/tests/fuzz/corpus/$t" \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 -malloc_limit_mb=64 \
    -max_len=16384 -print_final_stats=1 -artifact_prefix="$findings/" >"$log" 2>&1 &
  local pid=$!
  printf '%s\n' "$pid" >"$dir/running/$t"
  wait "$pid" || status=$?
  # Interrupted (Ctrl-C, or the campaign stopping it): the slice is not counted. A fuzzer killed
  # by a signal it did not handle (the kernel's OOM killer) is a finding.
  if grep -q 'libFuzzer: run interrupted' "$log"; then return 0; fi
  local after; after=$(find "$findings" -type f | wc -l)
  local new=$((after - before))
  [ $status -ne 0 ] && [ $new -eq 0 ] && new=1  # a failure that left no input
  local user sys wall
  read -r user sys wall < <(grep -E '^[0-9.]+ [0-9.]+ [0-9.]+$' "$times" | tail -1) ||
    { echo "fuzz-campaign.sh: no times in $times; slice not counted" >&2; return 0; }
  local line execs cov ft corp
  line=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  execs=$(sed -nE 's/^stat::number_of_executed_units: *([0-9]+).*/\1/p' "$log" | tail -1)
  cov=$(sed -nE 's/.* cov: ([0-9]+).*/\1/p' <<<"$line")
  ft=$(sed -nE 's/.* ft: ([0-9]+).*/\1/p' <<<"$line")
  corp=$(sed -nE 's/.* corp: ([0-9]+).*/\1/p' <<<"$line")
  local row
  row=$(printf '%s\t%s\t%.2f\t%.2f\t%s\t%s\t%s\t%s\t%s' "$stamp" "$t" \
    "$(awk -v u="$user" -v s="$sys" 'BEGIN { print u + s }')" "$wall" "${execs:-0}" \
    "${cov:-0}" "${ft:-0}" "${corp:-0}" "$new")
  # One write of one short line to a file opened for appending: never interleaved or torn.
  { flock 7; printf '%s\n' "$row" >&7; } 7>>"$ledger"
  printf '%s\n' "$row"
  if [ $new -gt 0 ]; then
    echo "  $t: FINDING, see $log and $findings/" >&2
    grep -m3 -E 'ERROR|SUMMARY|terminate called|what\(\)' "$log" | sed 's/^/    /' >&2 || true
  fi
}

worker() {
  local t seconds now
  while :; do
    seconds=$slice
    if [ -n "$until_epoch" ]; then
      now=$(date +%s)
      [ $((until_epoch - now)) -ge 10 ] || return 0
      [ $((until_epoch - now)) -ge "$seconds" ] || seconds=$((until_epoch - now))
    fi
    { flock 8; t=$(pick_target); [ -z "$t" ] || : >"$dir/running/$t"; } 8>"$dir/campaign.pick"
    [ -n "$t" ] || return 0
    run_slice "$t" "$seconds"
    rm -f "$dir/running/$t"
  done
}

# Stops the workers first (so none records or starts a slice), then the fuzzers they ran: the
# children of the /usr/bin/time processes named in DIR/running. libFuzzer's TERM handler
# allocates; landing while the fuzzer holds ASan's allocator lock, it waits for that lock forever
# (seen: both threads in the allocator's futex, TERM blocked, the process alive minutes later).
# A fuzzer still there after 5 s is killed.
stop() {
  trap - INT TERM
  local w f pid tries left
  local slices=()
  for w in "${workers[@]}"; do kill "$w" 2>/dev/null || true; done
  for f in "$dir"/running/*; do
    [ -s "$f" ] && slices+=("$(cat "$f")")
  done
  for pid in "${slices[@]}"; do pkill -TERM -P "$pid" 2>/dev/null || true; done
  for ((tries = 0; tries < 50; tries++)); do
    left=0
    for pid in "${slices[@]}"; do pgrep -P "$pid" >/dev/null && left=1; done
    [ $left -eq 1 ] || break
    sleep 0.1
  done
  for pid in "${slices[@]}"; do pkill -KILL -P "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$dir/running"
  echo "fuzz-campaign.sh: stopped; the slices that ended are in $ledger" >&2
  exit 130
}
trap stop INT TERM

printf '%s\n' "$ledger_header"
workers=()
for ((j = 0; j < jobs; j++)); do worker & workers+=($!); done
wait
print_totals

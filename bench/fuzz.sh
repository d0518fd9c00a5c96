#!/usr/bin/env bash
# bench/fuzz.sh — runs the libFuzzer targets of tests/fuzz, one after the other (one fuzzer
# process at a time), each for SECONDS, and prints per target the executions, executions per
# second, coverage (edges, features), corpus size and findings.
#
#   bash bench/fuzz.sh SECONDS [TARGET...]      (TARGET: pfm ptx sidecar ... ; default: all)
#
# Builds the `fuzz` preset into build/fuzz first when its targets are missing (or uses
# $RANGEFLOW_FUZZ_BUILD, a build configured with -DRANGEFLOW_FUZZ=ON). Each target starts from
# its seeds in tests/fuzz/corpus/TARGET (never written) and the inputs earlier runs found in
# BUILD/fuzz-corpus/TARGET. Limits: any single allocation over 64 MiB, an RSS over 1 GiB, an
# input taking over 10 s, a leak, an ASan or UBSan report or an uncaught exception is a finding;
# its input goes to BUILD/fuzz-findings/TARGET/. Exit status 1 if any target found something.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/.." && pwd)
all_targets=(pfm ptx sidecar graph_yaml aln translations grid_file ply journal checkpoint spill_block)
if [ $# -lt 1 ] || ! [[ "$1" =~ ^[0-9]+$ ]]; then
  sed -n '2,13p' "$0" >&2
  exit 2
fi
seconds=$1; shift
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  [[ " ${all_targets[*]} " == *" $t "* ]] ||
    { echo "fuzz.sh: unknown target '$t' (valid: ${all_targets[*]})" >&2; exit 2; }
done

build=${RANGEFLOW_FUZZ_BUILD:-$root/build/fuzz}
if [ -z "${RANGEFLOW_FUZZ_BUILD:-}" ]; then
  missing=0
  for t in "${targets[@]}"; do [ -x "$build/tests/fuzz/fuzz_$t" ] || missing=1; done
  if [ $missing -eq 1 ]; then
    (cd "$root" && cmake --preset fuzz >/dev/null && cmake --build --preset fuzz >/dev/null)
  fi
fi

printf '%-12s %7s %11s %9s %7s %7s %7s %9s\n' target seconds execs execs/s cov ft corpus findings
found_any=0
for t in "${targets[@]}"; do
  exe="$build/tests/fuzz/fuzz_$t"
  [ -x "$exe" ] || { echo "fuzz.sh: $exe is missing; build the fuzz preset" >&2; exit 1; }
  corpus="$build/fuzz-corpus/$t"; findings="$build/fuzz-findings/$t"; log="$build/fuzz-logs/$t.log"
  mkdir -p "$corpus" "$findings" "$(dirname "$log")"
  before=$(find "$findings" -type f | wc -l)
  status=0
  "$exe" "$corpus" "$root/tests/fuzz/corpus/$t" -max_total_time="$seconds" -timeout=10 \
    -rss_limit_mb=1024 -malloc_limit_mb=64 -max_len=16384 -print_final_stats=1 \
    -artifact_prefix="$findings/" >"$log" 2>&1 || status=$?
  after=$(find "$findings" -type f | wc -l)
  new=$((after - before))
  # libFuzzer's last status line: "#N DONE cov: C ft: F corp: K/..." (or the last "#N ..." line
  # before a finding), and its final stats.
  line=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  execs=$(sed -nE 's/^stat::number_of_executed_units: *([0-9]+).*/\1/p' "$log" | tail -1)
  rate=$(sed -nE 's/^stat::average_exec_per_sec: *([0-9]+).*/\1/p' "$log" | tail -1)
  cov=$(sed -nE 's/.* cov: ([0-9]+).*/\1/p' <<<"$line")
  ft=$(sed -nE 's/.* ft: ([0-9]+).*/\1/p' <<<"$line")
  corp=$(sed -nE 's/.* corp: ([0-9]+).*/\1/p' <<<"$line")
  if [ $status -ne 0 ] && [ $new -eq 0 ]; then new=1; fi  # a failure that left no input
  printf '%-12s %7s %11s %9s %7s %7s %7s %9s\n' "$t" "$seconds" "${execs:-?}" "${rate:-?}" \
    "${cov:-?}" "${ft:-?}" "${corp:-?}" "$new"
  if [ $new -gt 0 ]; then
    found_any=1
    echo "  $t: see $log and $findings/" >&2
    grep -m3 -E 'ERROR|SUMMARY|terminate called|what\(\)' "$log" | sed 's/^/    /' >&2 || true
  fi
done
exit $found_any

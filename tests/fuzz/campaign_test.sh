#!/usr/bin/env bash
# tests/fuzz/campaign_test.sh — bench/fuzz-campaign.sh as a user runs it, on one target (aln) of
# the fuzz build in $RANGEFLOW_FUZZ_BUILD: refused arguments; a slice that ends adds one ledger
# line with its CPU time and executions; one stopped half-way adds none and leaves no fuzzer
# running; a second campaign on the same directory is refused; the totals add up.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
campaign=$root/bench/fuzz-campaign.sh
: "${RANGEFLOW_FUZZ_BUILD:?give the fuzz build: RANGEFLOW_FUZZ_BUILD=DIR}"
work=$(mktemp -d /tmp/rangeflow-campaign-test.XXXXXX)
trap 'pkill -TERM -f "$work/" 2>/dev/null; rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
lines() { [ -f "$work/c/ledger.tsv" ] && wc -l <"$work/c/ledger.tsv" || echo 0; }

# Refused arguments: exit 2, the reason named, nothing created.
out=$(bash "$campaign" --dir "$work/c" --slice 5 aln 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q "at least 10" <<<"$out" || fail "--slice 5: exit $rc, '$out'"
out=$(bash "$campaign" --dir "$work/c" nosuch 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q "unknown target 'nosuch'" <<<"$out" || fail "unknown target: exit $rc, '$out'"
inside=$root/campaign-test-$$
out=$(bash "$campaign" --dir "$inside" aln 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q "inside the repository" <<<"$out" || fail "--dir in the checkout: exit $rc, '$out'"
[ ! -e "$inside" ] || { fail "a refused --dir was created: $inside"; rm -rf "$inside"; }
[ ! -e "$work/c" ] || fail "a refused run created $work/c"

# One slice of 10 s that ends: one line, with CPU time, executions and no finding.
bash "$campaign" --dir "$work/c" --slice 10 --until "now + 16 seconds" aln >"$work/run1.out" 2>&1
rc=$?
[ $rc -eq 0 ] || fail "the campaign exited $rc: $(tail -5 "$work/run1.out")"
[ "$(lines)" -eq 2 ] || fail "expected the header and 1 slice in the ledger, got $(lines) lines"
IFS=$'\t' read -r _ target cpu wall execs cov ft corpus findings < <(sed -n 2p "$work/c/ledger.tsv")
[ "${target:-}" = aln ] || fail "the slice's target is '${target:-}'"
awk -v c="${cpu:-0}" -v w="${wall:-0}" 'BEGIN { exit !(c > 1 && w >= 9 && w < 20) }' ||
  fail "the slice's cpu_s ${cpu:-} and wall_s ${wall:-} are not those of a 10 s slice"
[ "${execs:-0}" -gt 1000 ] || fail "the slice ran ${execs:-0} inputs"
[ "${cov:-0}" -gt 0 ] && [ "${ft:-0}" -gt 0 ] || fail "no coverage recorded (cov ${cov:-}, ft ${ft:-})"
[ "${findings:-x}" = 0 ] || fail "findings '${findings:-}' on the aln reader"
[ -d "$work/c/corpus/aln" ] || fail "no corpus directory"
grep -qE '^aln +1 ' "$work/run1.out" || fail "the totals at the end do not show aln's slice"

# Stopped half-way (TERM, as Ctrl-C): exit 130, no line added, no fuzzer left behind.
bash "$campaign" --dir "$work/c" --slice 60 aln >"$work/run2.out" 2>&1 &
pid=$!
sleep 4
pgrep -f "$work/c/corpus/aln" >/dev/null || fail "no fuzzer ran in the second campaign"
# A second campaign on the same directory meanwhile is refused.
out=$(bash "$campaign" --dir "$work/c" --slice 10 aln 2>&1); rc=$?
[ $rc -eq 1 ] && grep -q "another campaign runs" <<<"$out" || fail "a second campaign: exit $rc, '$out'"
kill -TERM $pid
wait $pid; rc=$?
[ $rc -eq 130 ] || fail "a stopped campaign exited $rc"
sleep 1
! pgrep -f "$work/c/corpus/aln" >/dev/null || fail "a fuzzer outlived its stopped campaign"
[ "$(lines)" -eq 2 ] || fail "the stopped slice was counted: $(lines) lines"
[ ! -e "$work/c/running" ] || fail "the stopped campaign left $work/c/running"

# A fuzzer that does not end on TERM (libFuzzer's handler can deadlock in ASan's allocator) is
# killed when the campaign stops, so none is left: a stand-in build whose aln target ignores TERM.
mkdir -p "$work/stuck/tests/fuzz"
printf '#!/bin/bash\ntrap "" TERM\nwhile :; do sleep 0.2; done\n' >"$work/stuck/tests/fuzz/fuzz_aln"
chmod +x "$work/stuck/tests/fuzz/fuzz_aln"
RANGEFLOW_FUZZ_BUILD=$work/stuck bash "$campaign" --dir "$work/s" --slice 60 aln >"$work/run3.out" 2>&1 &
pid=$!
sleep 3
pgrep -f "$work/s/corpus/aln" >/dev/null || fail "the stand-in fuzzer did not start"
kill -TERM $pid
wait $pid; rc=$?
[ $rc -eq 130 ] || fail "a campaign stopped with a stuck fuzzer exited $rc"
sleep 0.5
! pgrep -f "$work/s/corpus/aln" >/dev/null || fail "a fuzzer that ignores TERM outlived its campaign"
pkill -KILL -f "$work/s/corpus/aln" 2>/dev/null || true

# The totals, as the table for bench/RESULTS.md.
table=$(bash "$campaign" --dir "$work/c" --totals --markdown)
grep -q '^| target | slices | CPU s |' <<<"$table" || fail "no table header: $table"
grep -qE '^\| aln \| 1 \| [0-9]+ \|' <<<"$table" || fail "no row for aln's slice: $table"
grep -qE '^\| pfm \| 0 \| 0 \|' <<<"$table" || fail "a target without slices is not shown as 0"

if [ $failures -gt 0 ]; then echo "campaign_test: $failures failures" >&2; exit 1; fi
echo "campaign_test: all checks passed"

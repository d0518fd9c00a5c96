#!/usr/bin/env bash
# bench/read-bandwidth.sh — the read bandwidth of the device holding a work directory, measured
# once, for the run report's "of read bw" column (engine/README.md, "Run figures"): writes a
# file of SIZE MiB there, reads it back ROUNDS times with O_DIRECT (so the page cache does not
# count), prints each round's MB/s and the median, and the line that gives it to rangeflow.
#
#   bench/read-bandwidth.sh WORKDIR [--size MIB] [--rounds N]
#
# Defaults: 1024 MiB, 3 rounds. The file is removed at the end. On a file system without
# O_DIRECT (tmpfs) it says so and prints nothing to set: the bandwidth stays unknown.
set -euo pipefail
dir=""; size=1024; rounds=3
while [ $# -gt 0 ]; do
  case "$1" in
    --size) size=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    -*) echo "read-bandwidth.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) [ -z "$dir" ] || { echo "read-bandwidth.sh: one WORKDIR only" >&2; exit 2; }; dir=$1; shift ;;
  esac
done
[ -n "$dir" ] || { echo "read-bandwidth.sh: give the work directory to measure (see --help)" >&2; exit 2; }
mkdir -p "$dir"
probe="$dir/.read-bandwidth-probe.$$"
trap 'rm -f "$probe"' EXIT
if ! dd if=/dev/urandom of="$probe" bs=1M count="$size" oflag=direct status=none 2>/dev/null; then
  echo "read-bandwidth.sh: $dir does not take O_DIRECT writes (tmpfs?): its read bandwidth stays unknown" >&2
  exit 1
fi
sync
speeds=()
for r in $(seq 1 "$rounds"); do
  start=$(date +%s.%N)
  dd if="$probe" of=/dev/null bs=4M iflag=direct status=none
  end=$(date +%s.%N)
  mbps=$(awk -v s="$start" -v e="$end" -v m="$size" 'BEGIN { printf "%.0f", m * 1048576 / 1e6 / (e - s) }')
  echo "round $r: $mbps MB/s"
  speeds+=("$mbps")
done
median=$(printf '%s\n' "${speeds[@]}" | sort -n | awk '{ a[NR] = $1 } END { print a[int((NR + 1) / 2)] }')
echo "median: $median MB/s (load $(cut -d' ' -f1 /proc/loadavg))"
echo "export RANGEFLOW_READ_BANDWIDTH=${median}MB/s"
